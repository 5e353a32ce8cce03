import sys

from tabletalk.cli import main

sys.exit(main())
