"""The former name of :mod:`pinvsc.control`, kept so that scripts written for it run.

``from pinvsc.controllers import Controller`` and
``pinvsc.controllers.from_description`` give the same objects as
:mod:`pinvsc.control` (this module is that module).
"""

import sys

from pinvsc import control

sys.modules[__name__] = control
