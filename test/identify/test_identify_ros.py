"""Through ROS: a recorded run of a perturbed gripper → identify → ``pose_predictor
scene:=fitted.yaml`` matches the perturbed simulator's settled poses.

``gripper_sim scene:=perturbed.yaml`` (E × 1.3), ``pid_controller`` and
``grasp_sequencer`` (three motions) over DDS on simulated time, recorded by
``bag_recorder``; ``soft-gripper identify BAG --fit E --pose-topic /object_pose/simulated
--out-scene fitted.yaml`` (the static fit: the live run's timing does not matter); then a
``pose_predictor`` on the fitted scene answers the settled joint angles to < 0.05 mm of
the simulator's settled poses, where the Table I scene misses by more.
"""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
import yaml
from deps import require
from ros_harness import ros_args

require('rosbags')

pytestmark = pytest.mark.ros

TOL_M = 0.05e-3


def test_record_identify_predict_through_ros(ros_processes, ros_node, tmp_path):
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    from soft_gripper import cli
    from soft_gripper.core.equilibrium import EquilibriumSolver
    from soft_gripper.identify import static
    from soft_gripper.io.bags import JOINT_NAMES
    from soft_gripper.io.scene_files import config_dir, load_scene
    from soft_gripper.io.series import read_series
    from soft_gripper.nodes import messages

    def stamp_s(msg):
        return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def deep_qos():
        return QoSProfile(depth=1000)

    data = yaml.safe_load((config_dir() / 'scenes' / 'table2.yaml').read_text())
    data['gripper']['E'] = data['gripper']['E'] * 1.3
    perturbed = tmp_path / 'perturbed.yaml'
    perturbed.write_text(yaml.safe_dump(data))
    seq_file = tmp_path / 'short.yaml'
    seq_file.write_text(
        'name: short\nhold_s: 1.5\nmotions_deg:\n  - [6, 6]\n  - [20, -10]\n  - [-2, 13]\n'
    )
    simtime = ('--ros-args', '-p', 'use_sim_time:=true')
    out = tmp_path / 'bag'
    rec = ros_processes.start(
        'bag_recorder', *ros_args(output=out, discovery_timeout_s=1.0, use_sim_time=True)
    )
    ros_processes.wait_for_log(rec, r'recording \d+ topic', timeout=90)
    # a slow real-time factor: the Python recorder keeps every state on a loaded machine
    sim = ros_processes.start(
        'gripper_sim',
        *simtime,
        '-p',
        'pacing:=synchronous',
        '-p',
        'real_time_factor:=0.2',
        '-p',
        'initial_state:=scene',
        '-p',
        f'scene:={perturbed}',
    )
    # bounded waits, generous: discovery and start-up take long on a loaded machine
    ros_processes.wait_for_log(
        rec,
        r'/joint_states: 1 publisher\(s\) found '
        r'\((gripper_sim|node name not discovered yet)\)',
        timeout=90,
    )
    ros_processes.wait_for_log(sim, r'\]: gripper_sim: ', timeout=90)
    ros_node.spin_for(1.0)
    pid = ros_processes.start('pid_controller', *simtime)
    ros_processes.wait_for_log(pid, r'\]: pid_controller: ', timeout=90)
    seq = ros_processes.start('grasp_sequencer', *simtime, '-p', f'sequence:={seq_file}')
    ros_node.wait_for(
        lambda: not seq.running(),
        timeout=300,
        what='the sequencer to play its three motions and exit',
    )
    # stop the controller first: the synchronous simulator's time then stands still while
    # it keeps its writer history alive for the recorder to drain (stopping the publisher
    # at once loses what a recorder lagging on a loaded machine has not received yet)
    ros_processes.stop(pid)
    ros_node.spin_for(10.0)
    ros_processes.stop(sim)
    ros_node.spin_for(1.0)
    ros_processes.kill(rec, signal.SIGINT)
    assert ros_processes.wait_for_exit(rec, 15.0) == 0, rec.describe()

    fitted = tmp_path / 'fitted.yaml'
    assert (
        cli.main(
            [
                'identify',
                str(out),
                '--fit',
                'E',
                '--pose-topic',
                '/object_pose/simulated',
                '--out-scene',
                str(fitted),
            ]
        )
        == 0
    )
    assert abs(load_scene(fitted).gripper.E / (0.232e6 * 1.3) - 1) < 0.01

    # the settled holds of the recording: the simulator's poses at their joint angles
    series = read_series(out, pose_topic='/object_pose/simulated')
    windows = static.settled_windows(series)
    # the last hold may end with the recording (the simulator is stopped after the sequence)
    assert len(windows) >= 2, (
        [(w.t0, w.t1) for w in windows],
        len(series.t),
        series.t[:1],
        series.t[-1:],
        float(np.max(np.diff(series.t))),
    )

    preds = ros_node.subscribe('/object_pose/predicted', PoseStamped, deep_qos())
    pred = ros_processes.start('pose_predictor', '--ros-args', '-p', f'scene:={fitted}')
    ros_processes.wait_for_log(pred, r'\]: pose_predictor: ', timeout=90)
    pub = ros_node.publisher('/joint_states', JointState, deep_qos())
    ros_node.wait_for_subscribers(pub)
    miss_fit, miss_tab = [], []
    base = load_scene('table2')
    tab = EquilibriumSolver(
        base.gripper, base.effects, base.kappa(), initial_pose=base.initial_pose
    )
    for k, w in enumerate(windows):
        stamp = 100.0 + k
        pub.publish(
            messages.arrays_to_joint_state(
                stamp, JOINT_NAMES, list(w.theta), [0.0, 0.0], list(w.effort)
            )
        )
        ros_node.wait_for(
            lambda: any(abs(stamp_s(p) - stamp) < 1e-6 for p in preds),
            timeout=30,
            what=f'the prediction of window {k}',
        )
        (p,) = [p for p in preds if abs(stamp_s(p) - stamp) < 1e-6][:1]
        x, y, _ = messages.pose_from_msg(p)
        miss_fit.append(math.hypot(x - w.pose[0], y - w.pose[1]))
        r = tab.solve(*w.theta, guess=w.pose)
        miss_tab.append(math.hypot(r.x - w.pose[0], r.y - w.pose[1]))
    assert max(miss_fit) < TOL_M, miss_fit
    assert max(miss_tab) > TOL_M, miss_tab
