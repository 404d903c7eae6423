"""F_opt: the estimate refined inside a learned motion manifold so that it agrees with what the
head camera saw.

Split by job: ``manifold`` is the convolutional autoencoder and the window representation it
reads and writes, ``manifold_train`` fits it, ``manifold_checkpoint`` stores it.
"""

import os

# As for F_est (``estimation/__init__``): passive OpenMP waiting, set before torch is imported.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
