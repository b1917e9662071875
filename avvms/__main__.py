import sys

from avvms.cli import main

sys.exit(main())
