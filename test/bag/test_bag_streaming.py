# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""``scrpe bag`` in bounded memory: small chunks and spools give the same bag and figures."""

import math

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.bag import processing, series
from scrpe_ros.bag.processing import process_bag, read_messages
from scrpe_ros.bag.series import kth_smallest, MessageSeries
from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
from scrpe_ros.bag.writing import STORAGES
from scrpe_ros.correction.pose_corrector import PoseCorrector
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model


@pytest.fixture(scope='module')
def corrector():
    robot = load_robot(robot_path('planar3'))
    return PoseCorrector(robot, load_compiled_model(robot, 2),
                         load_errors(errors_path('planar3'), robot))


def messages(path):
    """Every message of a bag as (topic, bag time, raw bytes), in storage order."""
    from rosbags.rosbag2 import Reader
    with Reader(path) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


@pytest.mark.parametrize('storage', STORAGES)
def test_small_chunks_and_spools_give_the_same_bag_csv_and_statistics(
        tmp_path, corrector, monkeypatch, storage):
    """Chunks of 7 messages, spools read 5 records at a time: byte-equal outputs."""
    robot = corrector.robot
    samples = synthetic_joint_states(robot.joint_names, 300, rate_hz=200.0,
                                     amplitude=1.2, bad_every=9, seed=4)
    write_joint_state_bag(tmp_path / 'in', samples, storage=storage)
    whole = process_bag(tmp_path / 'in', tmp_path / 'whole', corrector,
                        csv_path=str(tmp_path / 'whole.csv'))
    monkeypatch.setattr(processing, 'CHUNK', 7)
    monkeypatch.setattr(series, 'READ_CHUNK', 5)
    monkeypatch.setattr(series, 'SELECT_LIMIT', 3)
    chunked = process_bag(tmp_path / 'in', tmp_path / 'chunked', corrector,
                          csv_path=str(tmp_path / 'chunked.csv'))
    assert messages(tmp_path / 'chunked') == messages(tmp_path / 'whole')
    assert (tmp_path / 'chunked.csv').read_bytes() == (tmp_path / 'whole.csv').read_bytes()
    assert chunked.processed == whole.processed == len(chunked.stamps_ns)
    # The figures against NumPy on what the bag holds (an independent reading).
    values = np.array([m.data for _, m in read_messages(tmp_path / 'chunked')[
        '/scrpe_node/error_magnitude']]) * 1e3
    for k, key in enumerate(('position_mm', 'orientation_mrad')):
        expected = (values[:, k].max(), values[:, k].mean(),
                    np.percentile(values[:, k], 95))
        assert chunked.statistics()[key] == pytest.approx(expected, rel=1e-13)
        assert whole.statistics()[key] == pytest.approx(expected, rel=1e-13)
    assert np.array_equal(chunked.magnitudes * 1e3, values)


@pytest.mark.parametrize('kind', ['normal', 'ties', 'constant', 'two values'])
def test_kth_smallest_is_numpy_partition(monkeypatch, kind):
    monkeypatch.setattr(series, 'SELECT_LIMIT', 10)
    rng = np.random.default_rng(5)
    x = {'normal': rng.normal(size=5000), 'ties': np.round(rng.normal(size=5000), 1),
         'constant': np.full(5000, 0.25),
         'two values': rng.choice([0.3, np.nextafter(0.3, 1)], 5000)}[kind]

    def chunks():
        return (x[i:i + 333] for i in range(0, x.size, 333))
    for k in (0, 1, 2500, 4750, 4999):
        assert kth_smallest(chunks, k, x.min(), x.max()) == np.partition(x, k)[k]


def test_long_series_plots_by_an_envelope_of_its_points(monkeypatch):
    """Every envelope point is a message's; the extremes are kept; time runs forward."""
    monkeypatch.setattr(series, 'READ_CHUNK', 64)
    rng = np.random.default_rng(6)
    n = 5000
    stamps = 10**9 + np.cumsum(rng.integers(1, 5, n)) * 10**6
    values = np.abs(rng.normal(size=(n, 2)))
    kept = MessageSeries()
    for i in range(0, n, 700):
        kept.append(stamps[i:i + 700], values[i:i + 700])
    lines = kept.plot_points(points=200)
    full = kept.plot_points(points=n)
    for k, (t, y) in enumerate(lines):
        assert 200 <= len(t) <= 2 * (200 + n // 64 + 1)
        assert np.all(np.diff(t) >= 0)
        index = np.searchsorted(stamps, np.round(t * 1e9).astype(np.int64) + stamps[0])
        assert np.array_equal(values[index, k], y)
        assert y.max() == values[:, k].max() and y.min() == values[:, k].min()
        assert np.array_equal(full[k][1], values[:, k])
        assert full[k][0] == pytest.approx((stamps - stamps[0]) * 1e-9, abs=0)
    assert math.isnan(MessageSeries().statistics()[0][0])
