// Independent MAVLink check for quadland-onboard (issue 6, must-show a), using the npm
// package node-mavlink (its own splitter, CRC and message classes generated from the MAVLink
// XML), not quadland's code.
//
//   node mavlink-check.js decode FILE   one JSON line per packet found in FILE's bytes:
//       {msgid, name, seq, sysid, compid, payloadLength, incompat, crc, crcRecomputed, fields}
//     and a last line {summary: {valid, invalid, unknown}} from node-mavlink's splitter
//     (invalid = CRC mismatches, unknown = ids without a CRC_EXTRA).
//   node mavlink-check.js encode FILE   writes MAVLink 2 frames made by node-mavlink that
//     quadland's parser must decode: ATTITUDE, HIGHRES_IMU and COMMAND_ACK, values as below.
'use strict';
const fs = require('fs');
const { Readable } = require('stream');
const mav = require('node-mavlink');

const REGISTRY = { ...mav.minimal.REGISTRY, ...mav.common.REGISTRY };

function plain(value) {
  if (typeof value === 'bigint') return value.toString();
  if (Array.isArray(value)) return value.map(plain);
  return value;
}

function decode(file) {
  const bytes = fs.readFileSync(file);
  const splitter = new mav.MavLinkPacketSplitter();
  const parser = new mav.MavLinkPacketParser();
  const out = [];
  parser.on('data', (packet) => {
    const clazz = REGISTRY[packet.header.msgid];
    const magic = mav.MSG_ID_MAGIC_NUMBER[packet.header.msgid];
    const crcRecomputed = mav.x25crc(packet.buffer, 1, 2, magic);
    const rec = {
      msgid: packet.header.msgid,
      name: clazz ? clazz.MSG_NAME : null,
      seq: packet.header.seq,
      sysid: packet.header.sysid,
      compid: packet.header.compid,
      payloadLength: packet.header.payloadLength,
      incompat: packet.header.incompatibilityFlags,
      crc: packet.crc,
      crcRecomputed,
      fields: {},
    };
    if (clazz) {
      const data = packet.protocol.data(packet.payload, clazz);
      for (const f of clazz.FIELDS) rec.fields[f.source] = plain(data[f.name]);
    }
    out.push(rec);
  });
  parser.on('end', () => {
    for (const r of out) console.log(JSON.stringify(r));
    console.log(JSON.stringify({ summary: { valid: splitter.validPackages,
      invalid: splitter.invalidPackages, unknown: splitter.unknownPackagesCount } }));
  });
  Readable.from([bytes]).pipe(splitter).pipe(parser);
}

function encode(file) {
  const proto = new mav.MavLinkProtocolV2(1, 1);  // the autopilot: system 1, component 1
  const frames = [];
  const att = new mav.common.Attitude();
  att.timeBootMs = 123456;
  att.roll = 0.05;
  att.pitch = -0.1;
  att.yaw = 1.5;
  att.rollspeed = 0.01;
  att.pitchspeed = -0.02;
  att.yawspeed = 0.03;
  frames.push(proto.serialize(att, 7));
  const imu = new mav.common.HighresImu();
  imu.timeUsec = BigInt('987654321012');
  imu.xacc = 0.5;
  imu.yacc = -0.25;
  imu.zacc = -9.7;
  imu.xgyro = 0.125;
  imu.temperature = 31.5;
  imu.fieldsUpdated = 0x3f;
  imu.id = 1;
  frames.push(proto.serialize(imu, 8));
  const ack = new mav.common.CommandAck();
  ack.command = 400;
  ack.result = 0;
  frames.push(proto.serialize(ack, 9));
  fs.writeFileSync(file, Buffer.concat(frames));
}

const [mode, file] = process.argv.slice(2);
if (mode === 'decode' && file) decode(file);
else if (mode === 'encode' && file) encode(file);
else {
  console.error('usage: node mavlink-check.js decode|encode FILE');
  process.exit(2);
}
