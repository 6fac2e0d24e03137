"""FMU plumbing shared by every reducer: ports, slave, build."""
