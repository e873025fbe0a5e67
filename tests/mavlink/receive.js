// The MAVLink side of the fw-sim round trip (tests/firmware-sim/mavlink_round_trip_test.cc):
// receives UDP datagrams on 127.0.0.1:PORT with node-mavlink, an independent MAVLink
// implementation (its own framing, CRC and CRC_EXTRA tables and field layouts), and writes what it
// decoded to OUT as JSON. Writes READY to stdout once listening; stops after IDLE_MS without data.
//   node receive.js PORT OUT [IDLE_MS]
'use strict';
const dgram = require('dgram');
const fs = require('fs');
const { MavLinkPacketSplitter, MavLinkPacketParser, minimal, common } = require('node-mavlink');

const [port, out, idle = '3000'] = process.argv.slice(2);
const registry = { ...minimal.REGISTRY, ...common.REGISTRY };
const result = { datagrams: 0, crc_errors: 0, unknown: 0, packets: [] };
const splitter = new MavLinkPacketSplitter({}, { onCrcError: () => ++result.crc_errors });
const parser = splitter.pipe(new MavLinkPacketParser());
const plain = (value) =>
  typeof value === 'bigint' ? value.toString() : Array.isArray(value) ? value.map(plain) : Number.isNaN(value) ? 'NaN' : value;
parser.on('data', (packet) => {
  const clazz = registry[packet.header.msgid];
  if (!clazz) {
    ++result.unknown;
    return;
  }
  const data = packet.protocol.data(packet.payload, clazz);
  const fields = {};
  for (const f of clazz.FIELDS) fields[f.source] = plain(data[f.name]);
  result.packets.push({
    magic: packet.header.magic,
    msgid: packet.header.msgid,
    name: clazz.MSG_NAME,
    seq: packet.header.seq,
    sysid: packet.header.sysid,
    compid: packet.header.compid,
    payload_length: packet.header.payloadLength,
    fields,
  });
});
const socket = dgram.createSocket('udp4');
let timer = null;
const finish = () => {
  socket.close();
  splitter.end();
  setTimeout(() => {
    fs.writeFileSync(out, JSON.stringify(result, null, 1));
    process.exit(0);
  }, 200);
};
const arm = () => {
  if (timer) clearTimeout(timer);
  timer = setTimeout(finish, Number(idle));
};
socket.on('message', (message) => {
  ++result.datagrams;
  splitter.write(message);
  arm();
});
socket.bind(Number(port), '127.0.0.1', () => {
  process.stdout.write('READY\n');
  arm();
});
