'use strict';
// Artillery processor for marion.yml: Marion's client protocol (docs/protocol.md)
// as a real client speaks it, with the round trip of every frame reported to
// Artillery.
//
// Metrics (they appear in Artillery's console and JSON report):
//   histograms  marion.frame_rtt     ms from sending a render to its JPEG received
//               marion.queue_ms, marion.render_ms, marion.encode_ms
//                                    the server's own times from each frame message
//               marion.outside_ms    frame_rtt less queue + render + encode: the network
//                                    path, the protocol and waits outside the timed stages
//               marion.jpeg_bytes    size of each JPEG
//               marion.welcome_rtt   ms from hello to welcome
//   counters    marion.renders_sent, marion.frames (JPEGs received whole)
//               marion.errors.<code> error answers by code (rate_limited, overloaded, ...)
//               marion.dropped       dropped answers (a render replaced by a newer one)
//               marion.bad_jpeg      a binary message not as the frame announced
//               marion.timeouts      no answer within answer_timeout_s
//               marion.closed.<code> the connection closed while the user still needed it
//                                    (WebSocket close code; the user fails)
//               marion.unsolicited.<type>  schema, views, tour messages
//
// Each function is an async step of Artillery's ws engine: the engine opens
// the WebSocket (context.ws, an instance of the `ws` package) before the
// first step and closes it after the last. A rejected step fails the virtual
// user (vusers.failed, errors.<message>).

const TWO_PI = 2 * Math.PI;

function numberVar(context, name, fallback) {
  const value = Number(context.vars[name]);
  return Number.isFinite(value) ? value : fallback;
}

function settings(context) {
  let params = context.vars.params;
  if (typeof params === 'string') {
    params = params.trim() === '' ? {} : JSON.parse(params);
  }
  return {
    width: Math.round(numberVar(context, 'width', 320)),
    height: Math.round(numberVar(context, 'height', 180)),
    quality: Math.round(numberVar(context, 'quality', 0)),
    preset: typeof context.vars.preset === 'string' ? context.vars.preset : '',
    params: params && typeof params === 'object' ? params : {},
    stepRad: (numberVar(context, 'orbit_step_deg', 3) * Math.PI) / 180,
    timeoutMs: numberVar(context, 'answer_timeout_s', 60) * 1000
  };
}

// One listener per connection turns the message stream into answers: a text
// message is parsed; a `frame` is held until the binary JPEG after it comes.
// `next()` resolves with the next answer (welcome, frame with its JPEG,
// dropped, error).
class Connection {
  constructor(ws, events) {
    this.ws = ws;
    this.events = events;
    this.answers = [];
    this.waiter = null;
    this.pendingFrame = null;
    this.closed = null;
    ws.on('message', (data, isBinary) => this.onMessage(data, isBinary));
    ws.on('close', (code) => this.onClose(code));
  }

  onMessage(data, isBinary) {
    // ws 7 gives text as a string, ws 8 gives a Buffer and isBinary.
    const binary = isBinary === undefined ? typeof data !== 'string' : isBinary;
    const at = performance.now();
    if (binary) {
      const frame = this.pendingFrame;
      this.pendingFrame = null;
      if (!frame) {
        this.events.emit('counter', 'marion.unexpected_binary', 1);
        return;
      }
      const bytes = Buffer.isBuffer(data) ? data : Buffer.from(data);
      this.deliver({ type: 'frame', message: frame, jpeg: bytes, at });
      return;
    }
    let message;
    try {
      message = JSON.parse(typeof data === 'string' ? data : data.toString('utf8'));
    } catch (err) {
      this.events.emit('counter', 'marion.bad_json', 1);
      return;
    }
    if (this.pendingFrame) {
      // A text message where the frame's JPEG was due.
      this.events.emit('counter', 'marion.bad_jpeg', 1);
      this.deliver({ type: 'bad_frame', message: this.pendingFrame, at });
      this.pendingFrame = null;
    }
    switch (message.type) {
      case 'frame':
        this.pendingFrame = message;
        return;
      case 'welcome':
      case 'dropped':
      case 'error':
        this.deliver({ type: message.type, message, at });
        return;
      default:
        this.events.emit('counter', `marion.unsolicited.${message.type}`, 1);
    }
  }

  // The engine closes the socket itself after the last step; only a close
  // while an answer is awaited, or before a send, is counted (the server
  // closed it: idle, shutting down, a slow reader, a message too large, the
  // connection cap).
  onClose(code) {
    this.closed = code;
    if (this.waiter) {
      const { reject, timer } = this.waiter;
      this.waiter = null;
      clearTimeout(timer);
      this.events.emit('counter', `marion.closed.${code}`, 1);
      reject(new Error(`marion_closed_${code}`));
    }
  }

  deliver(answer) {
    if (this.waiter) {
      const { resolve, timer } = this.waiter;
      this.waiter = null;
      clearTimeout(timer);
      resolve(answer);
    } else {
      this.answers.push(answer);
    }
  }

  next(timeoutMs) {
    if (this.answers.length > 0) {
      return Promise.resolve(this.answers.shift());
    }
    if (this.closed !== null) {
      this.events.emit('counter', `marion.closed.${this.closed}`, 1);
      return Promise.reject(new Error(`marion_closed_${this.closed}`));
    }
    return new Promise((resolve, reject) => {
      const timer = setTimeout(() => {
        this.waiter = null;
        this.events.emit('counter', 'marion.timeouts', 1);
        reject(new Error('marion_timeout'));
      }, timeoutMs);
      this.waiter = { resolve, reject, timer };
    });
  }

  send(object) {
    if (this.closed !== null) {
      this.events.emit('counter', `marion.closed.${this.closed}`, 1);
      return Promise.reject(new Error(`marion_closed_${this.closed}`));
    }
    return new Promise((resolve, reject) => {
      this.ws.send(JSON.stringify(object), (err) => (err ? reject(err) : resolve()));
    });
  }
}

// The welcome's framing camera turned by angle (radians) about the vertical
// axis through its target, as bench/server/load.py orbits.
function orbitCamera(camera, angle) {
  const eye = camera.eye;
  const target = camera.target;
  const dx = eye[0] - target[0];
  const dy = eye[1] - target[1];
  const radius = Math.hypot(dx, dy);
  const start = Math.atan2(dy, dx);
  return {
    eye: [target[0] + radius * Math.cos(start + angle),
      target[1] + radius * Math.sin(start + angle), eye[2]],
    target,
    up: camera.up || [0, 0, 1],
    fov_deg: camera.fov_deg || 40
  };
}

async function hello(context, events) {
  const connection = new Connection(context.ws, events);
  const config = settings(context);
  const started = performance.now();
  await connection.send({ type: 'hello' });
  let answer;
  do {
    answer = await connection.next(config.timeoutMs);
  } while (answer.type !== 'welcome');
  events.emit('histogram', 'marion.welcome_rtt', answer.at - started);
  let camera = answer.message.camera;
  if (!camera || !Array.isArray(camera.eye) || !Array.isArray(camera.target)) {
    camera = { eye: [0, -30, 12], target: [0, 0, 0], up: [0, 0, 1], fov_deg: 40 };
  }
  context.marion = {
    connection,
    config,
    camera,
    angle: Math.random() * TWO_PI,
    nextId: 1
  };
}

async function renderFrame(context, events) {
  const state = context.marion;
  const { connection, config } = state;
  const id = state.nextId++;
  const request = {
    type: 'render',
    id,
    width: config.width,
    height: config.height,
    camera: orbitCamera(state.camera, state.angle)
  };
  if (config.quality >= 1 && config.quality <= 100) {
    request.quality = config.quality;
  }
  if (config.preset) {
    request.preset = config.preset;
  }
  if (Object.keys(config.params).length > 0) {
    request.params = config.params;
  }
  state.angle = (state.angle + config.stepRad) % TWO_PI;

  const started = performance.now();
  await connection.send(request);
  events.emit('counter', 'marion.renders_sent', 1);
  // Exactly one answer per render (docs/protocol.md); an answer for another
  // id cannot come in this closed loop, but is skipped if it does.
  let answer;
  do {
    answer = await connection.next(config.timeoutMs);
    if (answer.message.id !== id) {
      events.emit('counter', 'marion.stale_answers', 1);
    }
  } while (answer.message.id !== id);

  switch (answer.type) {
    case 'frame': {
      const frame = answer.message;
      const jpeg = answer.jpeg;
      const whole = jpeg.length === frame.bytes && jpeg[0] === 0xff && jpeg[1] === 0xd8;
      if (!whole) {
        events.emit('counter', 'marion.bad_jpeg', 1);
        return;
      }
      const rtt = answer.at - started;
      events.emit('histogram', 'marion.frame_rtt', rtt);
      events.emit('counter', 'marion.frames', 1);
      events.emit('histogram', 'marion.jpeg_bytes', jpeg.length);
      let server = 0;
      for (const key of ['queue_ms', 'render_ms', 'encode_ms']) {
        if (typeof frame[key] === 'number') {
          events.emit('histogram', `marion.${key}`, frame[key]);
          server += frame[key];
        }
      }
      // What the network path, the protocol and the waits outside the
      // server's timed stages add to this frame.
      events.emit('histogram', 'marion.outside_ms', Math.max(0, rtt - server));
      if (frame.cache) {
        events.emit('counter', `marion.cache.${frame.cache}`, 1);
      }
      return;
    }
    case 'dropped':
      events.emit('counter', 'marion.dropped', 1);
      return;
    case 'error':
      events.emit('counter', `marion.errors.${answer.message.code || 'unknown'}`, 1);
      return;
    default:
      // bad_frame: counted as marion.bad_jpeg already.
      return;
  }
}

module.exports = { hello, renderFrame, orbitCamera };
