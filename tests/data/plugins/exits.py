"""A plugin whose import calls sys.exit(0), as a script-turned-module might."""
import sys

sys.exit(0)
