# The idealised explorer: exploration ends as soon as no frontier is reachable (unreachable
# frontiers are not tried explore_lite's way). Simulator version 1 was this explorer; the
# shipped model's training data were built with it and are reproduced run for run by this
# file with the code of commit f3996b2 (simulator version 2), not by later versions, whose
# scan schedule and recoveries differ.
frontiers:
  attempt_unreachable: false
