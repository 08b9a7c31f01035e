"""The compiled engine (`sim.engine: compiled`, the `fast` extra): the numpy loop's steps in
numba kernels, kept equal to it by the tests. `loop` holds the step kernel and batches,
`shapes` the obstacles, `fields` the fields and controllers, `escape` the escape, `motion`
moving obstacles."""
