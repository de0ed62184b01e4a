"""A seeded junk publisher for the graph fuzz test, run as its own process.

``python tests/helpers/junk_flood.py RATE_HZ SECONDS SEED``: publishes malformed but valid-typed
messages on every input topic of the graph (90 % on ``cycle/speed_ref``, the flood of issue
24 item 3), for SECONDS at about RATE_HZ, then prints ``published N`` and exits. Only malformed
content: steps no reader accepts (bad frame ids, beyond every bound), NaN/inf/huge values under
such steps, non-numeric texts, episode events with lone surrogates, huge and nested JSON, so a
correct graph rejects every one and its episode's result stays exact.
"""
from __future__ import annotations

import json
import random
import sys
import time

BAD_STEPS = ["abc", "", "-1", "1e3", " 1", "²", "9" * 16, "1" * 5000, str(10 ** 7), str(10 ** 9)]
"""frame_id values no reader takes as a step (10⁷: beyond the sim's reference lookahead)."""
POOL = 1000
"""Distinct junk messages, published round-robin."""
NUMBERS = [float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 0.0, 5.0]


def _events(rng: random.Random) -> str:
    return rng.choice([
        '{"kind":"end","episode":0,"cycle":"\\ud800","n_steps":5,"info":{"source":"vehicle_sim"}}',
        json.dumps({"kind": "start", "episode": 0, "cycle": "x" * 10_000, "n_steps": 5}),
        "[" * 20_000, '{"kind":"start","episode":-1,"cycle":"X","n_steps":5}',
        json.dumps({"kind": "start", "episode": 0, "cycle": "X", "n_steps": 5,
                    "info": {"source": "cycle_player", "dt_s": 1.0,
                             "deep": [[[[[[[[[[1]]]]]]]]]]}}),
        '{"kind":"start","episode":0,"cycle":"X","n_steps":5,"t_s":NaN}'])


def main(rate_hz: float, seconds: float, seed: int) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import AccelStamped, TwistStamped
    from std_msgs.msg import Float64MultiArray, String
    from hev_msgs_py import qos, topics
    rng = random.Random(seed)
    rclpy.init()
    node = rclpy.create_node("junk_flood")
    deep = qos.deep_qos(qos.STATE_QOS)
    pub = {t: node.create_publisher(topics.topic(t).msg_type, t,
                                    qos.EVENTS_QOS if t == topics.EPISODE_EVENTS else deep)
           for t in (topics.CYCLE_SPEED_REF, topics.CYCLE_ACCEL_REF, topics.EMS_ENGINE_CMD,
                     topics.VEHICLE_STEP, topics.VEHICLE_ENERGY, topics.VEHICLE_SPEED,
                     topics.EPISODE_EVENTS)}

    def one(i: int):          # 90 % on cycle/speed_ref, the rest spread over the other topics
        step = rng.choice(BAD_STEPS)
        if i % 10 != 0:
            msg = TwistStamped()
            msg.header.frame_id, msg.twist.linear.x = step, rng.choice(NUMBERS)
            return topics.CYCLE_SPEED_REF, msg
        i //= 10
        if i % 100 == 1:
            return topics.EPISODE_EVENTS, String(data=_events(rng))
        if i % 10 == 2:
            msg = DiagnosticArray(status=[DiagnosticStatus(name=rng.choice(["hev/engine_cmd", "x"]),
                                  values=[KeyValue(key="power_eng_w", value=rng.choice(
                                      ["nan", "1e999", "abc", "5000"]))])])
            msg.header.frame_id = step
            return rng.choice([topics.EMS_ENGINE_CMD, topics.VEHICLE_ENERGY]), msg
        if i % 10 == 3:
            data = [rng.choice(NUMBERS)] * rng.randint(0, 9)
            return topics.VEHICLE_STEP, Float64MultiArray(data=data)
        msg = rng.choice([TwistStamped, AccelStamped])() if i % 10 == 4 else TwistStamped()
        msg.header.frame_id = step
        vec = msg.twist.linear if isinstance(msg, TwistStamped) else msg.accel.linear
        vec.x = rng.choice(NUMBERS)
        topic = (topics.CYCLE_SPEED_REF if isinstance(msg, TwistStamped) else
                 topics.CYCLE_ACCEL_REF)
        return (topics.VEHICLE_SPEED if i % 10 == 5 else topic), msg
    from rclpy.serialization import serialize_message
    pool = [one(i) for i in range(POOL)]            # pre-serialized: raw publishes reach 10 kHz
    pool = [(pub[topic], serialize_message(msg)) for topic, msg in pool]
    t0, n = time.monotonic(), 0
    while (now := time.monotonic()) - t0 < seconds:
        due = int((now - t0) * rate_hz)
        while n < due:
            publisher, data = pool[n % POOL]
            publisher.publish(data)
            n += 1
        time.sleep(0.001)
    print(f"published {n}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])))
