import sys

from mgcore.cli import main

sys.exit(main())
