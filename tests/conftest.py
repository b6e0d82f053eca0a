import torch
from helpers import one_thread, seeded  # noqa: F401  (autouse fixtures for every test)

# Tests run on small tensors, where a second intra-op thread costs more than it gains (and on a busy
# 2-core machine far more): one thread, deterministic; also while collecting and in module fixtures.
torch.set_num_threads(1)
