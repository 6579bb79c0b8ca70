import sys

from ninepool_ti.cli import main

sys.exit(main())
