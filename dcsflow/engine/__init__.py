"""The engine: graph files, the node API, plans, the store, executors, the driver and the core
commands. It imports nothing of dcsflow outside this package and knows no face."""
