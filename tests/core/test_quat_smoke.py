import numpy as np

from engine.core import quat


def test_euler_round_trip_all_orders():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-3.0, 3.0, (200, 3))
    for order in quat.EULER_ORDERS:
        q = quat.from_euler(angles, order)
        back = quat.from_euler(quat.to_euler(q, order), order)
        assert np.allclose(np.abs(quat.dot(q, back)), 1.0, atol=1e-9)
