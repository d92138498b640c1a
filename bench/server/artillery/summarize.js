#!/usr/bin/env node
'use strict';
// Summary of an Artillery JSON report of marion.yml (run.sh calls it):
//   node summarize.js report.json [--metrics metrics.txt] [--json summary.json]
// prints frames, errors by code, dropped answers and the frame round trip
// percentiles; with --metrics it adds the server's own count of frames and
// errors (its /metrics text taken before it stopped) as a cross-check.

const fs = require('fs');

function parseArgs(argv) {
  const args = { report: null, metrics: null, json: null };
  for (let i = 0; i < argv.length; i++) {
    if (argv[i] === '--metrics') {
      args.metrics = argv[++i];
    } else if (argv[i] === '--json') {
      args.json = argv[++i];
    } else if (!args.report) {
      args.report = argv[i];
    } else {
      throw new Error(`unexpected argument ${argv[i]}`);
    }
  }
  if (!args.report) {
    throw new Error('usage: summarize.js report.json [--metrics metrics.txt] [--json out.json]');
  }
  return args;
}

// Sums of the server's Prometheus samples by metric name (labels summed).
function serverCounts(text) {
  const sums = {};
  const errors = {};
  for (const line of text.split('\n')) {
    const match = /^([a-z_]+)(\{[^}]*\})?\s+([0-9.eE+-]+)$/.exec(line.trim());
    if (!match) continue;
    const [, name, labels, value] = match;
    sums[name] = (sums[name] || 0) + Number(value);
    if (name === 'marion_errors_total' && labels) {
      const code = /code="([^"]*)"/.exec(labels);
      if (code && Number(value) > 0) errors[code[1]] = (errors[code[1]] || 0) + Number(value);
    }
  }
  return { sums, errors };
}

function round(value, digits = 1) {
  return typeof value === 'number' ? Number(value.toFixed(digits)) : null;
}

function main() {
  const args = parseArgs(process.argv.slice(2));
  const report = JSON.parse(fs.readFileSync(args.report, 'utf8'));
  const aggregate = report.aggregate || {};
  const counters = aggregate.counters || {};
  const summaries = aggregate.summaries || {};
  const rtt = summaries['marion.frame_rtt'] || {};
  const first = aggregate.firstMetricAt || aggregate.firstCounterAt;
  const last = aggregate.lastMetricAt || aggregate.lastCounterAt;
  const seconds = first && last ? (last - first) / 1000 : null;

  const errors = {};
  for (const [name, value] of Object.entries(counters)) {
    if (name.startsWith('marion.errors.')) errors[name.slice('marion.errors.'.length)] = value;
  }
  // Failures of the virtual users themselves (timeouts, closed connections,
  // connection errors), as Artillery counts them.
  const vuserErrors = {};
  for (const [name, value] of Object.entries(counters)) {
    if (name.startsWith('errors.')) vuserErrors[name.slice('errors.'.length)] = value;
  }
  const closed = {};
  for (const [name, value] of Object.entries(counters)) {
    if (name.startsWith('marion.closed.')) closed[name.slice('marion.closed.'.length)] = value;
  }

  const summary = {
    vusers_created: counters['vusers.created'] || 0,
    vusers_completed: counters['vusers.completed'] || 0,
    vusers_failed: counters['vusers.failed'] || 0,
    renders_sent: counters['marion.renders_sent'] || 0,
    frames: counters['marion.frames'] || 0,
    seconds: round(seconds),
    frames_per_s: seconds ? round((counters['marion.frames'] || 0) / seconds, 2) : null,
    errors,
    dropped: counters['marion.dropped'] || 0,
    bad_jpeg: counters['marion.bad_jpeg'] || 0,
    timeouts: counters['marion.timeouts'] || 0,
    closed,
    vuser_errors: vuserErrors,
    rtt_ms: {
      count: rtt.count || 0,
      min: round(rtt.min), p50: round(rtt.p50), p95: round(rtt.p95),
      p99: round(rtt.p99), max: round(rtt.max), mean: round(rtt.mean)
    },
    server_ms_p50: {
      queue: round((summaries['marion.queue_ms'] || {}).p50, 2),
      render: round((summaries['marion.render_ms'] || {}).p50, 2),
      encode: round((summaries['marion.encode_ms'] || {}).p50, 2)
    },
    outside_ms: {
      p50: round((summaries['marion.outside_ms'] || {}).p50, 2),
      p99: round((summaries['marion.outside_ms'] || {}).p99, 2)
    },
    jpeg_bytes_p50: round((summaries['marion.jpeg_bytes'] || {}).p50, 0),
    welcome_rtt_ms_p50: round((summaries['marion.welcome_rtt'] || {}).p50)
  };
  if (args.metrics && fs.existsSync(args.metrics)) {
    const { sums, errors: serverErrors } = serverCounts(fs.readFileSync(args.metrics, 'utf8'));
    summary.server = {
      frames_total: sums.marion_frames_total ?? null,
      errors_total: serverErrors,
      dropped_total: sums.marion_dropped_total ?? null,
      connections_total: sums.marion_connections_total ?? null
    };
  }

  const list = (object) => {
    const entries = Object.entries(object);
    return entries.length ? entries.map(([k, v]) => `${k}=${v}`).join(' ') : 'none';
  };
  const lines = [
    `virtual users   created ${summary.vusers_created}, completed ${summary.vusers_completed}, failed ${summary.vusers_failed}`,
    `renders sent    ${summary.renders_sent}`,
    `frames          ${summary.frames} (JPEG received whole)` +
      (summary.frames_per_s !== null ? `, ${summary.frames_per_s}/s over ${summary.seconds} s` : ''),
    `errors          ${list(errors)}`,
    `dropped         ${summary.dropped}; bad JPEG ${summary.bad_jpeg}; timeouts ${summary.timeouts}`,
    `closed early   ${list(closed)}; user failures ${list(vuserErrors)}`,
    `frame rtt (ms)  p50 ${summary.rtt_ms.p50}  p95 ${summary.rtt_ms.p95}  p99 ${summary.rtt_ms.p99}` +
      `  (min ${summary.rtt_ms.min}, max ${summary.rtt_ms.max}, n ${summary.rtt_ms.count})`,
    `server p50 (ms) queue ${summary.server_ms_p50.queue}  render ${summary.server_ms_p50.render}` +
      `  encode ${summary.server_ms_p50.encode}; JPEG p50 ${summary.jpeg_bytes_p50} bytes`,
    `outside server  p50 ${summary.outside_ms.p50} ms, p99 ${summary.outside_ms.p99} ms (rtt less queue + render + encode)`
  ];
  if (summary.server) {
    lines.push(`server /metrics frames ${summary.server.frames_total}, errors ${list(summary.server.errors_total)},` +
      ` dropped ${summary.server.dropped_total}, connections ${summary.server.connections_total}`);
  }
  process.stdout.write(lines.join('\n') + '\n');
  if (args.json) {
    fs.writeFileSync(args.json, JSON.stringify(summary, null, 2) + '\n');
  }
}

try {
  main();
} catch (err) {
  process.stderr.write(`summarize.js: ${err.message}\n`);
  process.exit(1);
}
