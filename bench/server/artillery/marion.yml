# Artillery load test of marion-server's WebSocket protocol (docs/protocol.md).
#
# Each virtual user opens ws://HOST:PORT/ws, says hello, then renders
# `frames` frames one at a time, as a real client does: it sends a render and
# waits for its `frame` text message and the binary JPEG after it before it
# sends the next. The camera moves along the welcome's framing orbit from a
# random start, so no two requests are alike. processor.js measures each
# frame's round trip and reports it as the histogram marion.frame_rtt (ms).
#
# run.sh runs this file against a server of its own inside a loopback-only
# network namespace. Against a server already running:
#
#   npx artillery run marion.yml --target ws://127.0.0.1:8080/ws \
#     -v '{"frames": 10, "width": 320, "height": 180}' \
#     --overrides '{"config": {"phases": [{"duration": 60, "arrivalRate": 1}]}}' \
#     --output /tmp/report.json
#
# That server needs --max-render-rate above what one connection asks for
# (default 30 renders/s), or answers are `rate_limited`; with its frame cache
# on (the default), repeats would be answered from the cache, which this
# scenario's moving camera avoids but other clients' traffic may not.
config:
  target: "ws://127.0.0.1:8080/ws"
  processor: "./processor.js"
  # Arrivals: run.sh replaces these with --overrides (its --ramp, --rate and
  # --duration options). Default: a 30 s ramp from 1 to 2 new users/s, then
  # 60 s at 2/s.
  phases:
    - name: ramp
      duration: 30
      arrivalRate: 1
      rampTo: 2
    - name: steady
      duration: 60
      arrivalRate: 2
  # Per-user settings; override any of them with -v '{"name": value}'.
  variables:
    frames: 10            # renders per virtual user, each awaited
    width: 320
    height: 180
    quality: 0            # JPEG quality 1..100; 0: leave it to the server
    preset: ""            # "", low, medium or high
    params: "{}"          # render parameters as JSON, e.g. '{"effects.fog": 0.2}'
    orbit_step_deg: 3     # camera turn between two renders of one user
    answer_timeout_s: 60  # longest wait for one answer before the user fails
  ws:
    # marion-server's frames are JPEG; compression would only cost CPU.
    perMessageDeflate: false
    maxPayload: 268435456
scenarios:
  - name: marion-frames
    engine: ws
    flow:
      - function: hello
      - loop:
          - function: renderFrame
        count: "{{ frames }}"
