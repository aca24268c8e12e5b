import sys

from gazeattn.cli import main

sys.exit(main())
