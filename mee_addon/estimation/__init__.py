"""F_est: full-body motion from two wrists (rotation, acceleration) and the head's 6DoF pose.

Split by job: ``dataset`` turns the Bandai Namco archive into training arrays, ``kinematics``
is forward kinematics in torch, ``features`` builds the network's inputs and decodes its
outputs (shared by training and inference, so they can never disagree), ``model`` holds the
two transformer stages, ``train`` fits them, ``infer`` runs them over whole takes,
``floor`` updates the floor level, ``metrics`` and ``evaluate`` score results.
"""

import os

# OpenMP threads that spin while waiting for work take the CPU from each other and from every
# other process on a busy machine: on a shared 2-core machine a training step ran 4x slower
# with 2 spinning threads than with 1, and 1.6x faster than 1 with passive waiting. Only
# effective before torch is first imported, which every torch user here does through this package.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
