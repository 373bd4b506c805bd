"""A stand-in node process for the run fault tests: ``fake_node.py BEHAVIOUR [name:=value ...]``.

Behaviours: ``sleep`` (until SIGINT), ``exit:N`` (exit N after 0.3 s), ``record`` / ``record:N``
(create the bag ``output:=`` with N /joint_states messages, then sleep), ``profile`` (print the
Fast DDS profile file's path and mode as ``PROFILE {json}`` on stderr, then sleep).

Like an rclpy node, the first SIGINT starts a clean shutdown (exit 0); a second SIGINT during
the 0.5 s shutdown raises KeyboardInterrupt with a traceback, as a node interrupted twice does.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import time

behaviour = sys.argv[1]
params = dict(item.partition(':=')[::2] for item in sys.argv[2:] if ':=' in item)
interrupted = []


def on_sigint(_signum, _frame):
    if interrupted:
        raise KeyboardInterrupt
    interrupted.append(time.monotonic())


signal.signal(signal.SIGINT, on_sigint)
kind, _, arg = behaviour.partition(':')
if kind == 'exit':
    time.sleep(0.3)
    sys.exit(int(arg))
if kind == 'record':
    from constrained_mocap_ros.bag import BagWriter
    from constrained_mocap_ros.bag.messages import joint_state_to_msg

    with BagWriter(params['output']) as writer:
        for i in range(int(arg or 0)):
            writer.write('/joint_states', joint_state_to_msg(['j'], [0.0], 1_000 + i), 1_000 + i)
if kind == 'profile':
    path = os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']
    print('PROFILE ' + json.dumps({'path': path, 'mode': os.stat(path).st_mode}), file=sys.stderr, flush=True)
while not interrupted:
    time.sleep(0.05)
time.sleep(0.5)  # shutting down
sys.exit(0)
