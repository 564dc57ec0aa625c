"""Each study of the dissertation as a function that regenerates its figure set.

``STUDIES[name](out_dir, progress=...)`` writes figures (PNG) and a summary into ``out_dir`` and
returns the list of paths written.
"""

from coaxflow.studies.chapter3 import reproduce_chapter3
from coaxflow.studies.chapter4 import reproduce_chapter4
from coaxflow.studies.chapter5 import reproduce_chapter5
from coaxflow.studies.chapter6 import reproduce_chapter6
from coaxflow.studies.chapter7 import chapter7_study, reproduce_chapter7
from coaxflow.studies.forward_flight import reproduce_forward_flight
from coaxflow.studies.harrington import reproduce_harrington
from coaxflow.studies.sensitivity import sensitivity_study
from coaxflow.studies.tandem import reproduce_tandem

STUDIES = {"chapter3": reproduce_chapter3, "chapter4": reproduce_chapter4, "chapter5": reproduce_chapter5}
STUDIES["chapter6"] = reproduce_chapter6
STUDIES["chapter7"] = chapter7_study
STUDIES["forward-flight"] = reproduce_forward_flight
STUDIES["harrington"] = reproduce_harrington
STUDIES["tandem"] = reproduce_tandem
STUDIES["sensitivity"] = sensitivity_study

__all__ = ["STUDIES", "reproduce_chapter3", "reproduce_chapter4", "reproduce_chapter5", "reproduce_chapter6", "reproduce_chapter7", "chapter7_study",
           "reproduce_forward_flight", "reproduce_harrington", "reproduce_tandem", "sensitivity_study"]
