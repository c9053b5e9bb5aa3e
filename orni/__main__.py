import sys

from orni.cli import main

sys.exit(main())
