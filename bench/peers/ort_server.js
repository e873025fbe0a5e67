// ONNX Runtime peer of the Kestrel benchmark: a long-lived process that the driver (kestrel_peers)
// talks to over stdin/stdout, one JSON object per line each way, so ONNX Runtime's start-up and
// session creation are never timed. Each frame is timed here, around session.run() alone.
//
// Requests:
//   {"cmd": "load", "id": S, "path": FILE, "threads": N, "optimized_path": FILE?}
//   {"cmd": "inputs", "id": S, "inputs": {NAME: {"file": F, "dims": [...], "type": "float32"|"int8"}}}
//   {"cmd": "time", "id": S, "frames": N}            -> {"ms": [N per-frame times]}
//   {"cmd": "outputs", "id": S, "dir": D}             -> runs once, writes D/output_<k>.bin (raw, little endian)
//   {"cmd": "quit"}
// Every reply is {"ok": true, ...} or {"ok": false, "error": MESSAGE}.
'use strict';

const fs = require('fs');
const path = require('path');
const readline = require('readline');
const ort = require('onnxruntime-node');

const sessions = new Map();  // id -> {session, feeds}

const typedArrays = {
  float32: Float32Array,
  int8: Int8Array,
  uint8: Uint8Array,
  int32: Int32Array,
};

function readTensor(spec) {
  const ArrayType = typedArrays[spec.type];
  if (!ArrayType) throw new Error(`unknown tensor type '${spec.type}'`);
  const bytes = fs.readFileSync(spec.file);
  const data = new ArrayType(bytes.buffer, bytes.byteOffset, bytes.byteLength / ArrayType.BYTES_PER_ELEMENT);
  return new ort.Tensor(spec.type, data.slice(), spec.dims);
}

function get(id) {
  const entry = sessions.get(id);
  if (!entry) throw new Error(`no session '${id}' (load it first)`);
  if (!entry.feeds) throw new Error(`session '${id}' has no inputs yet`);
  return entry;
}

async function handle(request) {
  switch (request.cmd) {
    case 'load': {
      const options = {
        intraOpNumThreads: request.threads,
        interOpNumThreads: 1,
        executionMode: 'sequential',
        graphOptimizationLevel: 'all',
      };
      if (request.optimized_path) options.optimizedModelFilePath = request.optimized_path;
      const session = await ort.InferenceSession.create(request.path, options);
      sessions.set(request.id, {session, feeds: null});
      return {inputs: session.inputNames, outputs: session.outputNames, version: ort.env.versions.node};
    }
    case 'inputs': {
      const entry = sessions.get(request.id);
      if (!entry) throw new Error(`no session '${request.id}'`);
      entry.feeds = {};
      for (const [name, spec] of Object.entries(request.inputs)) entry.feeds[name] = readTensor(spec);
      return {};
    }
    case 'time': {
      const {session, feeds} = get(request.id);
      const ms = [];
      for (let i = 0; i < request.frames; ++i) {
        const start = process.hrtime.bigint();
        await session.run(feeds);
        ms.push(Number(process.hrtime.bigint() - start) / 1e6);
      }
      return {ms};
    }
    case 'outputs': {
      const {session, feeds} = get(request.id);
      const results = await session.run(feeds);
      const outputs = {};
      session.outputNames.forEach((name, k) => {
        const tensor = results[name];
        const file = path.join(request.dir, `output_${k}.bin`);
        const data = tensor.data;
        fs.writeFileSync(file, Buffer.from(data.buffer, data.byteOffset, data.byteLength));
        outputs[name] = {file, dims: tensor.dims, type: tensor.type};
      });
      return {outputs};
    }
    case 'quit':
      process.exit(0);
    default:
      throw new Error(`unknown command '${request.cmd}'`);
  }
}

// Requests are handled one at a time, in order.
const lines = readline.createInterface({input: process.stdin});
let queue = Promise.resolve();
lines.on('line', (line) => {
  queue = queue.then(async () => {
    let reply;
    try {
      reply = Object.assign({ok: true}, await handle(JSON.parse(line)));
    } catch (error) {
      reply = {ok: false, error: String(error && error.message ? error.message : error)};
    }
    process.stdout.write(JSON.stringify(reply) + '\n');
  });
});
lines.on('close', () => queue.then(() => process.exit(0)));
