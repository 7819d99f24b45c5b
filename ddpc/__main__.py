import sys

from ddpc.cli import main

sys.exit(main())
