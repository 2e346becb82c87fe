"""Model file input/output: the OpenSim importer and the muscle-and-obstacle file."""
