# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Bags as ros2 bag users have them, in and out of ``scrpe bag``.

Reading: compressed bags (file, message and mcap chunk compression, the last also
written by the ``mcap`` library with lz4 and zstd chunks, as rosbag2's mcap plugin
writes them), split bags, metadata.yaml versions 4 to 9, no metadata.yaml: each gives
the same output, byte for byte, as the plain bag. Writing: ``--compression-mode``,
``--max-bag-size``, ``--max-bag-duration`` (content equal to the plain output, parts
within the limits and all listed). Damage: an mcap file cut at several offsets (what
is recovered is exactly a prefix of the recording) and a split bag with a part
deleted, refused (status 2) or read with ``--allow-damaged`` (status 1).
"""

import os
from pathlib import Path
import shutil

from conftest import errors_path, robot_path
import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v8, parse_qos
from scrpe_ros.bag.message_types import typestore
from scrpe_ros.bag.storage import joint_state_cdr, synthetic_joint_states, write_joint_state_bag
from scrpe_ros.bag.writing import BagOptions, MIN_SPLIT_SIZE, STORAGES
from scrpe_ros.cli import main as cli_main
from scrpe_ros.correction.topics import JOINT_STATE
import yaml

NAMES = ['joint1', 'joint2', 'joint3']
COUNT = 600
#: Bytes closing a part adds after the last size check: the mcap summary section
#: (schemas, channels, chunk and message indexes, statistics: about 5 kB for the four
#: output topics) or the rounding of a sqlite3 file to its 4 kB pages.
CLOSING_SLACK = 8192
ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'


def samples(count=COUNT, seed=5):
    return synthetic_joint_states(NAMES, count, rate_hz=100.0, seed=seed)


def bag_args(input_bag, output, *extra):
    return ['bag', str(input_bag), '--robot', robot_path('planar3'), '--errors',
            errors_path('planar3'), '--output', str(output)] + list(extra)


def run(capsys, input_bag, output, *extra):
    status = cli_main(bag_args(input_bag, output, *extra))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def raw_messages(path):
    """[(topic, bag time, CDR bytes)] of a bag (directory or storage file), in order."""
    with Reader(Path(path)) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def metadata(path) -> dict:
    with open(Path(path) / 'metadata.yaml', encoding='utf-8') as stream:
        return yaml.safe_load(stream)['rosbag2_bagfile_information']


def write_with_rosbags(path, states, storage, mode=None, qos=()):
    """Write joint states with rosbags' Writer and its compression ``mode`` (or none)."""
    writer = Writer(path, version=9, storage_plugin=StoragePlugin[storage.upper()])
    if mode is not None:
        writer.set_compression(mode, CompressionFormat.ZSTD)
    with writer:
        connection = writer.add_connection('/joint_states', JOINT_STATE,
                                           typestore=typestore(),
                                           offered_qos_profiles=list(qos))
        for state in states:
            writer.write(connection, state.bag_time_ns, joint_state_cdr(state))


def write_with_mcap_library(path, states, compression, chunk_size=16384):
    """Write an mcap file as rosbag2's mcap plugin does: ros2 profile, small chunks."""
    from mcap.writer import CompressionType, Writer as McapWriter
    msgdef, _ = typestore().generate_msgdef(JOINT_STATE, ros_version=2)
    with open(path, 'wb') as stream:
        writer = McapWriter(stream, chunk_size=chunk_size,
                            compression=CompressionType[compression.upper()])
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(JOINT_STATE, 'ros2msg', msgdef.encode())
        channel = writer.register_channel('/joint_states', 'cdr', schema,
                                          {'offered_qos_profiles': ''})
        for k, state in enumerate(states):
            writer.add_message(channel, state.bag_time_ns, joint_state_cdr(state),
                               state.bag_time_ns, k)
        writer.finish()


@pytest.fixture(scope='module')
def plain(tmp_path_factory):
    """Write an uncompressed input and its output for each storage: the reference."""
    out = {}
    for storage in STORAGES:
        work = tmp_path_factory.mktemp(f'plain_{storage}')
        write_joint_state_bag(work / 'in', samples(), storage=storage)
        assert cli_main(bag_args(work / 'in', work / 'out')) == 0
        out[storage] = (work / 'in', work / 'out')
    return out


# --------------------------------------------------------------------------- reading

@pytest.mark.parametrize('storage, mode', [
    ('sqlite3', CompressionMode.FILE), ('sqlite3', CompressionMode.MESSAGE),
    ('mcap', CompressionMode.FILE), ('mcap', CompressionMode.MESSAGE),
    ('mcap', CompressionMode.STORAGE)])
def test_compressed_bags_read_as_the_plain_one(tmp_path, capsys, plain, storage, mode):
    write_with_rosbags(tmp_path / 'in', samples(), storage, mode)
    if mode == CompressionMode.FILE:
        stored = metadata(tmp_path / 'in')['relative_file_paths'][0]
        assert (tmp_path / 'in' / stored).read_bytes()[:4] == ZSTD_MAGIC
    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out')
    assert status == 0 and err == ''
    assert raw_messages(tmp_path / 'out') == raw_messages(plain[storage][1])


@pytest.mark.parametrize('compression', ['lz4', 'zstd', 'none'])
def test_mcap_chunks_of_the_mcap_library(tmp_path, capsys, plain, compression):
    from mcap.reader import make_reader
    (tmp_path / 'in').mkdir()
    write_with_mcap_library(tmp_path / 'in' / 'in.mcap', samples(), compression)
    with open(tmp_path / 'in' / 'in.mcap', 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) == 6  # 16 kB chunks of 600 states
    assert {c.compression for c in chunks} == {'' if compression == 'none' else compression}
    # A directory with its one storage file and no metadata.yaml, as a recording
    # that never closed leaves it; and the file itself.
    for source in (tmp_path / 'in', tmp_path / 'in' / 'in.mcap'):
        status, out, err = run(capsys, source, tmp_path / 'out', '--force')
        assert status == 0 and err == ''
        assert raw_messages(tmp_path / 'out') == raw_messages(plain['mcap'][1])


@pytest.mark.parametrize('storage', STORAGES)
def test_split_bags_read_as_the_plain_one(tmp_path, capsys, plain, storage):
    write_joint_state_bag(tmp_path / 'in', samples(), storage=storage,
                          options=BagOptions(max_bag_duration=1.0))
    assert len(metadata(tmp_path / 'in')['relative_file_paths']) == 6
    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out')
    assert status == 0 and err == ''
    assert raw_messages(tmp_path / 'out') == raw_messages(plain[storage][1])


def as_version(path, version: int) -> None:
    """Rewrite a version 9 metadata.yaml as rosbag2 of ``version`` (4 to 9) wrote it."""
    document = yaml.safe_load((path / 'metadata.yaml').read_text())
    information = document['rosbag2_bagfile_information']
    information['version'] = version
    for topic in information['topics_with_message_count']:
        meta = topic['topic_metadata']
        if version <= 8:  # version 9 changed the QoS serialisation (a list, enum names)
            meta['offered_qos_profiles'] = dump_qos_v8(parse_qos(meta['offered_qos_profiles']))
        if version <= 6:
            meta.pop('type_description_hash')
    dropped = {8: [], 7: ['ros_distro'], 6: ['ros_distro'],
               5: ['ros_distro', 'custom_data'], 4: ['ros_distro', 'custom_data', 'files']}
    for key in dropped.get(version, []):
        information.pop(key)
    (path / 'metadata.yaml').write_text(yaml.safe_dump(document))


@pytest.mark.parametrize('version', range(4, 10))
@pytest.mark.parametrize('storage', STORAGES)
def test_metadata_versions_4_to_9(tmp_path, capsys, plain, storage, version):
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    sensor_data = Qos(QosHistory.KEEP_LAST, 5, QosReliability.BEST_EFFORT,
                      QosDurability.VOLATILE, QosTime(0, 0), QosTime(0, 0),
                      QosLiveliness.AUTOMATIC, QosTime(0, 0), False)
    write_with_rosbags(tmp_path / 'in', samples(), storage, qos=[sensor_data])
    as_version(tmp_path / 'in', version)
    assert metadata(tmp_path / 'in')['version'] == version
    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out')
    assert status == 0 and err == ''
    assert raw_messages(tmp_path / 'out') == raw_messages(plain[storage][1])


@pytest.mark.parametrize('storage', STORAGES)
def test_a_bag_without_metadata_yaml(tmp_path, capsys, plain, storage):
    shutil.copytree(plain[storage][0], tmp_path / 'in')
    os.unlink(tmp_path / 'in' / 'metadata.yaml')
    (stored,) = os.listdir(tmp_path / 'in')
    for source in (tmp_path / 'in', tmp_path / 'in' / stored):
        status, out, err = run(capsys, source, tmp_path / 'out', '--force')
        assert status == 0 and err == ''
        assert raw_messages(tmp_path / 'out') == raw_messages(plain[storage][1])


# --------------------------------------------------------------------------- writing

def stored_payloads(path):
    """Return the message data as stored in a bag's one storage file (still compressed)."""
    (name,) = metadata(path)['relative_file_paths']
    with Reader(Path(path) / name) as reader:
        return [bytes(raw) for _, _, raw in reader.messages()]


def check_parts(path) -> list:
    """Every storage file is listed, and each part holds what its entry says; [entry]."""
    information = metadata(path)
    names = information['relative_file_paths']
    assert sorted(os.listdir(path)) == sorted(names + ['metadata.yaml'])
    files = information['files']
    assert [f['path'] for f in files] == names
    assert sum(f['message_count'] for f in files) == information['message_count']
    for entry in files:
        if entry['path'].endswith('.zstd'):
            continue
        times = [t for _, t, _ in raw_messages(Path(path) / entry['path'])]
        start = entry['starting_time']['nanoseconds_since_epoch']
        assert len(times) == entry['message_count']
        assert min(times) == start and max(times) == start + entry['duration']['nanoseconds']
    return files


@pytest.mark.parametrize('mode', ['file', 'message'])
@pytest.mark.parametrize('storage', STORAGES)
def test_compression_options(tmp_path, capsys, plain, storage, mode):
    status, out, err = run(capsys, plain[storage][0], tmp_path / 'out',
                           '--compression-mode', mode, '--compression-format', 'zstd')
    assert status == 0 and err == ''
    assert out.endswith(f'-> {tmp_path / "out"} ({storage}, zstd {mode} compression, '
                        'frame base_link)\n')
    assert raw_messages(tmp_path / 'out') == raw_messages(plain[storage][1])
    information = metadata(tmp_path / 'out')
    # rosbag2 reads the mode case-insensitively (compression_mode_from_string).
    assert information['compression_mode'].upper() == mode.upper()
    assert information['compression_format'] == 'zstd'
    (name,) = information['relative_file_paths']
    if mode == 'file':
        assert name.endswith('.zstd')
        assert (tmp_path / 'out' / name).read_bytes()[:4] == ZSTD_MAGIC
    else:
        payloads = stored_payloads(tmp_path / 'out')
        assert len(payloads) == 4 * COUNT
        assert all(p[:4] == ZSTD_MAGIC for p in payloads)
    check_parts(tmp_path / 'out')


@pytest.fixture(scope='module')
def long_input(tmp_path_factory):
    """Map storage to (input, plain output) of 2000 states (about 1 MB of output)."""
    out = {}
    for storage in STORAGES:
        work = tmp_path_factory.mktemp(f'long_{storage}')
        write_joint_state_bag(work / 'in', samples(2000, seed=8), storage=storage)
        assert cli_main(bag_args(work / 'in', work / 'out')) == 0
        out[storage] = (work / 'in', work / 'out')
    return out


@pytest.mark.parametrize('storage', STORAGES)
def test_max_bag_size(tmp_path, capsys, long_input, storage):
    limit = 2 * MIN_SPLIT_SIZE
    status, out, err = run(capsys, long_input[storage][0], tmp_path / 'out',
                           '--max-bag-size', str(limit))
    assert status == 0 and err == ''
    assert raw_messages(tmp_path / 'out') == raw_messages(long_input[storage][1])
    files = check_parts(tmp_path / 'out')
    sizes = [os.path.getsize(tmp_path / 'out' / f['path']) for f in files]
    assert len(files) >= 4 and out.rstrip().endswith(f'{len(files)} parts, frame base_link)')
    assert [f['path'] for f in files] == \
        [f'out_{k}.{"db3" if storage == "sqlite3" else "mcap"}' for k in range(len(files))]
    # Each part but the last reached the limit, and passed it by no more than closing it
    # adds: split where ros2 bag record splits.
    assert all(limit <= size <= limit + CLOSING_SLACK for size in sizes[:-1]), sizes
    assert sizes[-1] <= limit + CLOSING_SLACK


@pytest.mark.parametrize('storage', STORAGES)
def test_max_bag_duration(tmp_path, capsys, long_input, storage):
    status, out, err = run(capsys, long_input[storage][0], tmp_path / 'out',
                           '--max-bag-duration', '1.5')
    assert status == 0 and err == ''
    assert raw_messages(tmp_path / 'out') == raw_messages(long_input[storage][1])
    files = check_parts(tmp_path / 'out')
    starts = [f['starting_time']['nanoseconds_since_epoch'] for f in files]
    assert len(files) == 14  # 20 s of bag time
    assert all(f['duration']['nanoseconds'] <= 1.5e9 for f in files)
    # A new part starts only with the message that would have passed the duration.
    next_starts = starts[1:]
    assert all(b - a > 1.5e9 for a, b in zip(starts, next_starts))


def test_split_and_file_compression(tmp_path, capsys, long_input):
    status, out, err = run(capsys, long_input['mcap'][0], tmp_path / 'out',
                           '--max-bag-size', str(MIN_SPLIT_SIZE * 3),
                           '--compression-mode', 'file')
    assert status == 0 and err == ''
    assert raw_messages(tmp_path / 'out') == raw_messages(long_input['mcap'][1])
    files = check_parts(tmp_path / 'out')
    assert len(files) >= 3
    assert all(f['path'] == f'out_{k}.mcap.zstd' for k, f in enumerate(files))
    assert metadata(tmp_path / 'out')['compression_mode'].upper() == 'FILE'


@pytest.mark.parametrize('extra, message', [
    (['--max-bag-size', '1000'], '--max-bag-size must be 0 (no splitting) or at least '
                                 '86016 bytes, got 1000'),
    (['--max-bag-duration', '-2'], '--max-bag-duration must be 0 (no splitting) or '
                                   'positive, got -2'),
])
def test_bad_split_options(tmp_path, capsys, plain, extra, message):
    status, out, err = run(capsys, plain['mcap'][0], tmp_path / 'out', *extra)
    assert status == 2 and out == ''
    assert err == f'scrpe bag: error: {message}\n'
    assert not (tmp_path / 'out').exists()


# --------------------------------------------------------------------------- damage

def seconds(ns: int) -> str:
    return f'{ns // 10**9}.{ns % 10**9:09d}'


def corrected_times(path):
    return [t for topic, t, _ in raw_messages(path) if topic == '/scrpe_node/corrected_pose']


@pytest.fixture(scope='module')
def recordings(tmp_path_factory):
    """Record two mcap files: rosbags' (12000 states, 1 MiB chunks), mcap's lz4 (3000)."""
    work = tmp_path_factory.mktemp('recordings')
    out = {}
    for name, count in (('rosbags', 12000), ('lz4', 3000)):
        states = samples(count, seed=9)
        write_with_rosbags(work / name, states, 'mcap')
        if name == 'lz4':
            os.unlink(work / name / 'lz4.mcap')
            write_with_mcap_library(work / name / 'lz4.mcap', states, 'lz4')
        assert cli_main(bag_args(work / name, work / f'{name}_out')) == 0
        out[name] = (work / name, work / f'{name}_out', states)
    return out


def summary_start(path) -> int:
    """Where an mcap file's summary section starts (from its footer record)."""
    data = Path(path).read_bytes()
    return int.from_bytes(data[-37 + 9:-37 + 17], 'little')


@pytest.mark.parametrize('writer, cut', [('lz4', 0.1), ('lz4', 0.5), ('lz4', 0.93),
                                         ('rosbags', 0.7), ('rosbags', 'summary')])
def test_a_truncated_mcap_gives_a_prefix(tmp_path, capsys, recordings, writer, cut):
    source, whole, states = recordings[writer]
    count = len(states)
    shutil.copytree(source, tmp_path / 'in')
    stored = tmp_path / 'in' / f'{writer}.mcap'
    size = os.path.getsize(stored)
    # Cut in the summary (after the last message): every message is still there.
    os.truncate(stored, summary_start(stored) + 10 if cut == 'summary' else int(size * cut))

    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out')
    assert status == 2 and out == '' and len(err.splitlines()) == 1
    assert f'({writer}.mcap truncated: no mcap footer); nothing written (--allow-damaged ' \
        'writes what was read)' in err
    assert not (tmp_path / 'out').exists()

    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out', '--allow-damaged')
    assert status == 1
    recovered = corrected_times(tmp_path / 'out')
    kept = len(recovered)
    assert kept == count if cut == 'summary' else 0 < kept < count
    # Exactly the first messages of the recording, the same bytes as from the whole file.
    assert recovered == [s.bag_time_ns for s in states[:kept]]
    assert raw_messages(tmp_path / 'out') == \
        [m for m in raw_messages(whole) if m[1] <= states[kept - 1].bag_time_ns]
    lost = count - kept
    line = f'damaged bag: {lost} of {count} messages lost'
    assert out.startswith(line) and line in err and 'exit status 1' in err
    if lost:
        first, _, last = out.split(line + ' between bag times ')[1].split()[:3]
        assert first == seconds(states[kept - 1].bag_time_ns)
        assert int(last.replace('.', '')) > states[-1].bag_time_ns
    else:
        assert out.startswith(line + f' ({writer}.mcap truncated: no mcap footer); ')


def test_a_truncated_mcap_with_no_message_left(tmp_path, capsys, recordings):
    source, _, states = recordings['rosbags']
    shutil.copytree(source, tmp_path / 'in')
    os.truncate(tmp_path / 'in' / 'rosbags.mcap', 100)
    # The recording's start and end (after its last message) from the metadata.
    start, end = seconds(states[0].bag_time_ns), seconds(states[-1].bag_time_ns + 1)
    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out', '--allow-damaged')
    assert status == 2 and out == ''
    assert err == (f'scrpe bag: error: {tmp_path / "in"}: damaged bag: 12000 of 12000 '
                   f'messages lost between bag times {start} and {end} s (rosbags.mcap '
                   'truncated: no mcap footer); no joint states on /joint_states usable for '
                   'planar3 (none read)\n')
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('storage', STORAGES)
def test_a_split_bag_with_a_part_missing(tmp_path, capsys, storage):
    states = samples(1000, seed=12)
    write_joint_state_bag(tmp_path / 'in', states, storage=storage,
                          options=BagOptions(max_bag_duration=1.0))
    files = metadata(tmp_path / 'in')['files']
    assert len(files) == 10
    gone = files[3]
    os.unlink(tmp_path / 'in' / gone['path'])
    start = gone['starting_time']['nanoseconds_since_epoch']
    end = start + gone['duration']['nanoseconds']
    missing = [s for s in states if start <= s.bag_time_ns <= end]
    assert len(missing) == gone['message_count']
    before = max(s.bag_time_ns for s in states if s.bag_time_ns < start)
    after = min(s.bag_time_ns for s in states if s.bag_time_ns > end)
    line = (f'damaged bag: {len(missing)} of 1000 messages lost between bag times '
            f'{seconds(before)} and {seconds(after)} s (missing part {gone["path"]})')

    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out')
    assert status == 2 and out == ''
    assert err == (f'scrpe bag: error: {tmp_path / "in"}: {line}; nothing written '
                   '(--allow-damaged writes what was read)\n')
    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out', '--allow-damaged')
    assert status == 1 and out.startswith(line + '; processed ')
    assert corrected_times(tmp_path / 'out') == \
        [s.bag_time_ns for s in states if s not in missing]


def test_a_truncated_mcap_without_metadata(tmp_path, capsys, recordings):
    source, _, states = recordings['lz4']
    shutil.copytree(source, tmp_path / 'in')
    os.unlink(tmp_path / 'in' / 'metadata.yaml')
    os.truncate(tmp_path / 'in' / 'lz4.mcap', os.path.getsize(tmp_path / 'in' / 'lz4.mcap') // 2)
    status, out, err = run(capsys, tmp_path / 'in', tmp_path / 'out', '--allow-damaged')
    assert status == 1
    kept = len(corrected_times(tmp_path / 'out'))
    assert 0 < kept < len(states)
    assert corrected_times(tmp_path / 'out') == [s.bag_time_ns for s in states[:kept]]
    assert out.startswith(f'damaged bag: 0 of {kept} messages lost (lz4.mcap truncated: no '
                          'mcap footer; the messages after the cut are not counted (no '
                          'metadata.yaml)); processed ')
