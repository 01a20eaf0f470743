"""The excitation stream as the nodes receive it (`ds_testbed.excitation_stream.ExcitationStream`),
without ROS: chunks in sample order, zeros for a joint a chunk lacks, and one behaviour for a
chunk that does not continue the stream: it is refused loudly."""
from types import SimpleNamespace

import pytest

from ds_testbed.excitation_stream import ExcitationGap, ExcitationStream

JOINTS = ('shake_table', 'amd')


def chunk(*rows):
    """Trajectory points of (table acceleration, AMD position) pairs."""
    return [SimpleNamespace(accelerations=[a, 0.0], positions=[0.0, x]) for a, x in rows]


def test_each_signal_reads_its_joint_and_its_field():
    table, reference = ExcitationStream('shake_table'), ExcitationStream('amd')
    for stream in (table, reference):
        stream.add(0, JOINTS, chunk((1.0, 0.1), (2.0, 0.2)))
        stream.add(2, JOINTS, chunk((3.0, 0.3)))
    assert list(table.samples) == [1.0, 2.0, 3.0]
    assert list(reference.samples) == [0.1, 0.2, 0.3]


def test_a_chunk_without_the_joint_gives_zeros():
    reference = ExcitationStream('amd')
    reference.add(0, ('shake_table',), [SimpleNamespace(accelerations=[1.0], positions=[0.0])]
                  * 3)
    assert list(reference.samples) == [0.0] * 3


def test_the_end_of_the_stream_gives_its_length():
    table = ExcitationStream('shake_table')
    table.add(0, JOINTS, chunk((1.0, 0.0), (2.0, 0.0)))
    assert not table.complete and table.total is None
    table.add(2, JOINTS, [])
    assert table.complete and table.total == len(table) == 2


@pytest.mark.parametrize('start, what', [(3, 'gap'), (1, 'overlap')])
def test_a_gap_or_an_overlap_is_refused_and_nothing_is_added(start, what):
    table = ExcitationStream('shake_table')
    table.add(0, JOINTS, chunk((1.0, 0.0), (2.0, 0.0)))
    with pytest.raises(ExcitationGap, match=f'gap or overlap: chunk starts at sample {start}, '
                       'expected 2'):
        table.add(start, JOINTS, chunk((9.0, 0.0)))
    assert list(table.samples) == [1.0, 2.0], what


def test_a_chunk_after_the_end_is_refused():
    table = ExcitationStream('shake_table')
    table.add(0, JOINTS, chunk((1.0, 0.0)))
    table.add(1, JOINTS, [])
    with pytest.raises(ExcitationGap, match='after the end of the stream'):
        table.add(1, JOINTS, chunk((2.0, 0.0)))
