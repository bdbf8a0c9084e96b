"""The radar game's track rule, on hand-made detection intervals."""

from radarplan.verify import radar_tracks


def test_detections_under_t_loss_apart_are_one_track():
    # The radar still holds the track 12 s after losing sight, so 306.6-321.6 is one
    # 15 s track; the next detection, 100 s later, starts a new one.
    tracks = radar_tracks([(306.6, 307.6), (320.1, 321.6), (421.6, 422.0)], t_loss=60.0)
    assert tracks == [(306.6, 321.6), (421.6, 422.0)]


def test_a_gap_of_exactly_t_loss_breaks_the_track():
    assert radar_tracks([(0.0, 1.0), (61.0, 62.0)], t_loss=60.0) == [(0.0, 1.0), (61.0, 62.0)]
