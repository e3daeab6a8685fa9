import sys

from grassland.cli import main

sys.exit(main())
