# The idealised explorer of simulator version 1: exploration ends as soon as no frontier is
# reachable (unreachable frontiers are not tried). The shipped model's training data were
# built with it; with this file a build reproduces them run for run.
frontiers:
  attempt_unreachable: false
