"""Every benchmark (`tabletalk bench NAME`), each figure beside a baseline measured in the same
run, on one harness (bench/harness.py). Nothing below tabletalk/ imports this package."""
