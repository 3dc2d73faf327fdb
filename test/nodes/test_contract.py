"""The contract's QoS profiles are defined once (soft_gripper/nodes/contract.py) and are
what docs/interfaces.md says of the topics."""

from __future__ import annotations

from pathlib import Path

from deps import require

require('rclpy')

from rclpy.qos import ReliabilityPolicy  # noqa: E402

from soft_gripper.nodes import contract  # noqa: E402

PKG = Path(contract.__file__).resolve().parent.parent


def test_no_node_file_or_the_demo_builds_its_own_profile():
    # bag_recorder mirrors the QoS its publishers offer: built at run time, on purpose
    allowed = {'contract.py', 'bag_recorder.py'}
    files = [p for p in (PKG / 'nodes').glob('*.py') if p.name not in allowed]
    offenders = [p.name for p in files + [PKG / 'demo.py'] if 'QoSProfile(' in p.read_text()]
    assert not offenders, offenders


def test_the_profiles_are_the_documented_ones():
    assert contract.STATE_PUBLISH_QOS.depth == 1000
    assert contract.COMMAND_QOS.depth == 1 and contract.CLOCK_QOS.depth == 1
    for q in (
        contract.STATE_PUBLISH_QOS,
        contract.STATE_SUBSCRIBE_QOS,
        contract.COMMAND_QOS,
        contract.LATEST_ONLY_QOS,
        contract.MONITOR_QOS,
    ):
        assert q.reliability == ReliabilityPolicy.RELIABLE
    assert contract.CLOCK_QOS.reliability == ReliabilityPolicy.BEST_EFFORT
    assert set(contract.BEST_EFFORT_TOPICS) == {contract.CLOCK}
    doc = (PKG.parent / 'docs' / 'interfaces.md').read_text()
    assert (
        '| publishes | `/joint_states` | `sensor_msgs/msg/JointState` | reliable, depth 1000' in doc
    )
    assert '| publishes | `/clock` | `rosgraph_msgs/msg/Clock` | best effort, depth 1 |' in doc


def test_every_contract_topic_name_has_its_type():
    names = {v for k, v in vars(contract).items() if k.isupper() and isinstance(v, str)}
    typed = names & set(contract.CONTRACT_TOPICS)
    assert typed == set(contract.CONTRACT_TOPICS), set(contract.CONTRACT_TOPICS) - typed
