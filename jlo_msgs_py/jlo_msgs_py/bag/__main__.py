import sys

from jlo_msgs_py import termination

termination.install(termination.STOPPED)  # before the bag modules are imported

from .cli import console_main  # noqa: E402

sys.exit(console_main())
