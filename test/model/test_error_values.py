# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The errors value (scrpe_ros.model.error_layout.ErrorValues): every form in, one shape out."""

import math

import numpy as np
import pytest
from scrpe_ros.model.error_layout import ErrorLayout, ErrorValues

#: Two joints, inch and degrees (as test_errors.py): every entry can be written down.
LAYOUT = ErrorLayout(('shoulder', 'elbow'), 0.0254, math.pi / 180)
LINKS = np.arange(1.0, 11.0).reshape(2, 5) * 1e-4
FULL = np.concatenate([LINKS.ravel(), np.arange(11.0, 23.0) * 1e-4])
#: The full vector of LINKS alone, written out: the links, then 12 zeros.
LINKS_VECTOR = np.array([1e-4 * k for k in range(1, 11)] + [0.0] * 12)


def forms():
    """(name, errors, the full vector they stand for)."""
    named = {'theta1': FULL[0], 'elbow.beta': FULL[9], 'base_z': FULL[12], 'Dtool_rz': FULL[21]}
    sparse = np.zeros(22)
    sparse[[0, 9, 12, 21]] = FULL[[0, 9, 12, 21]]
    return [('none', None, np.zeros(22)), ('full vector', FULL, FULL),
            ('list', FULL.tolist(), FULL), ('tuple', tuple(FULL.tolist()), FULL),
            ('strided view', np.repeat(FULL, 2)[::2], FULL),
            ('links (N, 5)', LINKS, LINKS_VECTOR), ('links as lists', LINKS.tolist(),
                                                    LINKS_VECTOR),
            ('ErrorValues', ErrorValues.from_vector(LAYOUT, FULL), FULL),
            ('mapping', named, sparse)]


@pytest.mark.parametrize('name, errors, expected', forms(), ids=[f[0] for f in forms()])
def test_each_form_gives_the_same_vector(name, errors, expected):
    values = ErrorValues.of(LAYOUT, errors)
    assert values.vector.dtype == np.float64 and values.vector.shape == (22,)
    assert values.vector.tolist() == expected.tolist()
    assert values.links.tolist() == expected[:10].reshape(2, 5).tolist()
    assert values.base.tolist() == expected[10:16].tolist()
    assert values.tool.tolist() == expected[16:].tolist()
    assert values.dof == 2


def test_the_parts_and_the_vector_agree():
    values = ErrorValues.from_links(LAYOUT, LINKS, FULL[10:16], FULL[16:])
    assert values.vector.tolist() == FULL.tolist()
    again = ErrorValues.from_vector(LAYOUT, values.vector)
    for part in ('links', 'base', 'tool', 'vector'):
        assert np.array_equal(getattr(again, part), getattr(values, part))
    assert ErrorValues.of(LAYOUT, values) is values
    assert values.replace(tool=np.zeros(6)).vector.tolist() == FULL[:16].tolist() + [0.0] * 6
    assert values.replace(links=np.zeros((2, 5))).vector[:10].tolist() == [0.0] * 10


def test_the_values_are_read_only_and_their_own():
    source = FULL.copy()
    values = ErrorValues.of(LAYOUT, source)
    source[:] = 1.0
    assert values.vector.tolist() == FULL.tolist()
    for part in (values.links, values.base, values.tool, values.vector):
        assert not part.flags.writeable
        with pytest.raises(ValueError):
            part[0] = 2.0
    with pytest.raises(AttributeError):
        values.links = LINKS


def test_the_smallest_array_form():
    links_only = ErrorValues.of(LAYOUT, LINKS)
    assert not links_only.has_frames
    assert links_only.smallest().shape == (2, 5) and links_only.smallest().flags.writeable
    assert np.array_equal(links_only.smallest(), LINKS)
    full = ErrorValues.of(LAYOUT, FULL)
    assert full.has_frames and np.array_equal(full.smallest(), FULL)
    assert ErrorValues.of(LAYOUT, None).smallest().tolist() == [[0.0] * 5] * 2


def test_rows_keep_their_leading_dimensions():
    rows = np.arange(66.0).reshape(3, 22)
    values = ErrorValues.of(LAYOUT, rows)
    assert values.links.shape == (3, 2, 5) and values.links[2, 1, 4] == 53.0
    assert values.base[1].tolist() == list(range(32, 38)) and values.tool[2, 0] == 60.0
    assert np.array_equal(values.vector, rows)
    values = ErrorValues.of(LAYOUT, np.ones((4, 2, 5)))
    assert values.links.shape == (4, 2, 5) and values.base.shape == values.tool.shape == (4, 6)
    assert not values.base.any() and not values.tool.any()
    assert values.vector.shape == (4, 22) and values.vector[:, :10].all()


def test_without_the_layout_the_shape_says_the_joint_count():
    assert ErrorValues.of(None, np.zeros((4, 5))).dof == 4
    assert ErrorValues.of(None, FULL).vector.tolist() == FULL.tolist()
    assert ErrorValues.of(None, np.zeros(5 * 6 + 12)).dof == 6


@pytest.mark.parametrize('shape', [(21,), (23,), (2, 6), (3, 5), (10,)])
def test_a_wrong_size_is_refused_in_one_line(shape):
    for convert in (ErrorValues.of, ErrorValues.from_vector, ErrorValues.from_links):
        if convert is ErrorValues.from_vector and len(shape) == 2:
            continue
        if convert is ErrorValues.from_links and len(shape) == 1:
            continue
        with pytest.raises(ValueError) as error:
            convert(LAYOUT, np.zeros(shape))
        assert str(error.value) == f'errors must have shape (2, 5) or (22,), got {shape}'
    with pytest.raises(ValueError) as error:
        ErrorValues.of(LAYOUT, ErrorValues.of(None, np.zeros((3, 5))))
    assert str(error.value) == 'errors must have shape (2, 5) or (22,), got (3, 5)'


@pytest.mark.parametrize('shape', [(13,), (5,), (3, 4), (2, 2, 5)])
def test_errors_alone_of_a_wrong_shape_are_refused_as_of_errors_says(shape):
    with pytest.raises(ValueError) as error:
        ErrorValues.of(None, np.zeros(shape))
    assert str(error.value) == f'errors must have shape (N, 5) or (5N + 12,), got {shape}'
    with pytest.raises(ValueError) as by_layout:
        ErrorLayout.of_errors(np.zeros(shape))
    assert str(by_layout.value) == str(error.value)


def test_an_unknown_name_is_refused():
    with pytest.raises(ValueError, match="unknown error parameter 'theta3'"):
        ErrorValues.of(LAYOUT, {'theta3': 1e-3})


def test_made_from_its_parts_it_keeps_copies():
    links, base = LINKS.tolist(), FULL[10:16].copy()
    values = ErrorValues(links, base, FULL[16:])
    base[:] = 0.0
    assert values.vector.tolist() == FULL.tolist() and not values.base.flags.writeable
    with pytest.raises(ValueError, match='do not fit together'):
        ErrorValues(LINKS, np.zeros(5), np.zeros(6))
