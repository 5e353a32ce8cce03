import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def _single_thread():
    """Small models run several times faster on one intra-op thread than on two that
    contend with other work on a 2-core machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
