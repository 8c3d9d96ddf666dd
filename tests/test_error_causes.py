"""Error classes of per-map calls: small hand-made maps with written-out answers."""

from __future__ import annotations

import numpy as np
import pytest

from handmade_maps import walled_room
from mapcomplete.errors import EvaluationError
from mapcomplete.evaluation.errorcauses import (
    MapFacts,
    Pocket,
    error_class,
    largest_pocket,
    map_kind,
    summarize_error_causes,
)
from mapcomplete.grid import Cell

U, O = int(Cell.UNKNOWN), int(Cell.OCCUPIED)


def test_visible_pocket_by_hand() -> None:
    truth, partial = walled_room(14, 14)
    partial[2:6, 2:6] = U  # a 4 x 4 corner the robot did not see, next to known free cells
    pk = largest_pocket(partial, truth, resolution_m=0.5)
    assert pk == Pocket(area_m2=16 * 0.25, width_m=4 * 0.5, visible=True)


def test_hidden_pocket_behind_a_wall() -> None:
    truth, partial = walled_room(14, 14)
    partial[1:-1, 8] = O  # a known wall splits the room; the part behind it is all unknown
    partial[1:-1, 9:-1] = U
    pk = largest_pocket(partial, truth, resolution_m=0.5)
    assert pk is not None and not pk.visible
    assert pk.area_m2 == pytest.approx(12 * 4 * 0.25)
    assert pk.width_m == pytest.approx(4 * 0.5)  # four cells wide (even: exact)


def test_no_pocket_when_nothing_or_only_slivers_are_unknown() -> None:
    truth, partial = walled_room(14, 14)
    assert largest_pocket(partial, truth, resolution_m=0.05) is None
    partial[1:-1, 1] = U  # a one-cell strip of shadow along the wall: DBSCAN noise
    assert largest_pocket(partial, truth, resolution_m=0.05) is None


def test_bad_input_is_an_evaluation_error() -> None:
    truth, partial = walled_room(14, 14)
    with pytest.raises(EvaluationError, match="truth_free_mask: expected a bool array of shape"):
        largest_pocket(partial, truth[:3], resolution_m=0.05)
    with pytest.raises(EvaluationError, match="resolution_m"):
        largest_pocket(partial, truth, resolution_m=0.0)
    with pytest.raises(EvaluationError, match="partial_cells"):
        largest_pocket(np.zeros((2, 2, 2), np.uint8), truth, resolution_m=0.05)
    with pytest.raises(EvaluationError, match="needs its pocket"):
        map_kind(MapFacts(p=0.9, explored=False, area_fraction=0.9))


VIS = Pocket(area_m2=2.0, width_m=1.0, visible=True)
HID = Pocket(area_m2=30.0, width_m=3.0, visible=False)


@pytest.mark.parametrize(
    ("facts", "want"),
    [
        (MapFacts(p=0.9, explored=False, area_fraction=0.5), "far"),
        (MapFacts(p=0.9, explored=False, area_fraction=0.95, pocket=VIS), "visible pocket"),
        (MapFacts(p=0.9, explored=False, area_fraction=0.95, pocket=HID), "hidden pocket"),
        (MapFacts(p=0.2, explored=True, area_fraction=1.0, door_pocket_m2=3.0), "door pocket"),
        (MapFacts(p=0.2, explored=True, area_fraction=1.0, door_pocket_m2=0.5), "other"),
        (MapFacts(p=0.2, explored=False, area_fraction=0.5), None),  # right calls
        (MapFacts(p=0.5, explored=True, area_fraction=1.0), None),  # p = θ is explored
    ],
)
def test_error_class_by_hand(facts: MapFacts, want: str | None) -> None:
    assert error_class(facts, theta=0.5) == want


def test_summary_by_hand() -> None:
    facts = [
        MapFacts(p=0.9, explored=False, area_fraction=0.95, pocket=VIS),  # FE, visible, 1-2 m2 bin
        MapFacts(p=0.1, explored=False, area_fraction=0.95, pocket=Pocket(1.5, 0.3, True)),  # right
        MapFacts(p=0.1, explored=False, area_fraction=0.95, pocket=HID),  # right
        MapFacts(p=0.1, explored=False, area_fraction=0.2),  # right
        MapFacts(p=0.2, explored=True, area_fraction=1.0, door_pocket_m2=2.0),  # FN, door pocket
        MapFacts(p=0.8, explored=True, area_fraction=1.0),  # right
    ]
    s = summarize_error_causes(facts, theta=0.5)
    assert s["maps"] == 6 and s["accuracy"] == pytest.approx(4 / 6, abs=1e-4)
    assert s["false_explored"]["visible pocket"] == {"maps": 1, "share_of_maps": 0.1667,
                                                     "of_this_kind_called_explored": 0.5}
    assert s["false_explored"]["hidden pocket"]["maps"] == 0
    assert s["false_explored"]["far"] == {"maps": 0, "share_of_maps": 0.0, "of_this_kind_called_explored": 0.0}
    assert s["false_not_explored"]["door pocket"]["of_this_kind_called_not_explored"] == 1.0
    assert s["not_explored_maps_by_kind"] == {"far": 1, "visible pocket": 2, "hidden pocket": 1}
    assert s["explored_maps_by_kind"] == {"door pocket": 1, "other": 1}
    by_area = s["not_explored_with_A_over_alpha_by_cluster_m2"]
    assert by_area["(1, 2] m2"] == {"maps": 2, "called_explored": 1, "share_called_explored": 0.5}
    assert by_area["(20, 100] m2"] == {"maps": 1, "called_explored": 0, "share_called_explored": 0.0}
    by_width = s["clusters_up_to_5m2_by_width_m"]
    assert by_width["(0.2, 0.4] m"]["maps"] == 1 and by_width["(0.8, 1.6] m"]["called_explored"] == 1
    assert summarize_error_causes([])["accuracy"] is None
