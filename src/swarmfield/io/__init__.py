"""Files, knowing nothing of UAVs: the strict YAML reader and writer (`yamlio`) and output
folders written whole or not at all (`folders`)."""
