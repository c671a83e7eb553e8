"""The flat-buffer layout (ccrobot.statics._layout) round trip.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.statics import _entry as statics_entry
from ccrobot.statics import _layout as statics_layout
from ccrobot.statics import (
    model_arrays,
)


@pytest.mark.parametrize("preset", ["single", "dual"])
def test_packed_model_buffers_round_trip_to_the_named_arrays(preset, request):
    model = model_arrays(request.getfixturevalue(preset))
    fmodel, imodel = statics_layout.pack_model(model)
    views = statics_entry.model_views(fmodel, imodel)
    (beam, ring_pre, node_ring, node_local, n_nodes, cross, material, mu, T_base_sensor,
     straight_lengths) = views[:10]
    np.testing.assert_array_equal(views.entry_directions, model.entry_directions)
    np.testing.assert_array_equal(views.ft_mode, model.ft_mode)
    np.testing.assert_array_equal(beam, model.beam)
    np.testing.assert_array_equal(ring_pre, model.ring_pre)
    np.testing.assert_array_equal(node_ring, model.node_ring)
    np.testing.assert_array_equal(node_local, model.node_local)
    np.testing.assert_array_equal(n_nodes, model.n_nodes)
    np.testing.assert_array_equal(cross, model.cross)
    np.testing.assert_array_equal(material, model.material)
    np.testing.assert_array_equal(T_base_sensor, model.T_base_sensor)
    np.testing.assert_array_equal(straight_lengths, model.straight_lengths)
    assert mu == model.mu


def test_output_buffer_unpacks_into_the_documented_shapes(dual):
    model = model_arrays(dual)
    n, (nc, J) = model.n_beams, model.node_ring.shape
    fout = statics_layout.output_buffer(5, n, J, nc)
    out = statics_layout.unpack_outputs(fout, (5,), n, J, nc)
    assert out["state"].shape == (5, n, 3) and out["tip_pose"].shape == (5, 4, 4)
    assert out["cable_points"].shape == (5, nc, J, 3)
    assert out["span_tensions"].shape == (5, nc, J - 1)
    assert sum(v.size for v in out.values()) == fout.size
    assert all(np.shares_memory(v, fout) for v in out.values())  # views, no copies
