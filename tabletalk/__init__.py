"""The tabletalk command line and the supervisor behind `tabletalk up`."""
