"""What a run gives and how it is measured: `Result` and its run folder (`result`), the
summary figures (`metrics`) and the shortest paths they compare against (`paths`), and the
paths a vehicle model flew for it (`flown`, written by ``swarmfield track``)."""
