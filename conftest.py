"""Every test process joins the bus without credentials unless its test makes some: the
deployment credentials `tabletalk up` keeps for a person (bus.credentials) are never read
or written by the suite (tests/test_access.py makes its own in a temporary folder)."""

import os

os.environ.setdefault("TABLETALK_AUTH", "off")
