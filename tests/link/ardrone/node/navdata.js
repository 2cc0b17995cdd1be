// Decodes navdata packets with the npm ar-drone parser and prints what it reports as JSON.
// stdin: a JSON array of hex strings, one packet each. stdout: a JSON array, one entry per
// packet: {ok: true, navdata: {...}} or {ok: false, error: "..."}.
'use strict';
const parseNavdata = require('ar-drone/lib/navdata/parseNavdata');

function report(navdata) {
  const options = Object.keys(navdata).filter(
    (key) => !['header', 'droneState', 'sequenceNumber', 'visionFlag'].includes(key));
  const out = {
    header: navdata.header,
    droneState: navdata.droneState,
    sequenceNumber: navdata.sequenceNumber,
    visionFlag: navdata.visionFlag,
    options: options,
  };
  if (navdata.demo) {
    const demo = navdata.demo;
    out.demo = {
      controlState: demo.controlState,
      flyState: demo.flyState,
      batteryPercentage: demo.batteryPercentage,
      frontBackDegrees: demo.frontBackDegrees,
      leftRightDegrees: demo.leftRightDegrees,
      clockwiseDegrees: demo.clockwiseDegrees,
      altitudeMeters: demo.altitudeMeters,
      velocity: demo.velocity,
    };
  }
  return out;
}

let input = '';
process.stdin.on('data', (chunk) => { input += chunk; });
process.stdin.on('end', () => {
  const results = JSON.parse(input).map((hex) => {
    try {
      return {ok: true, navdata: report(parseNavdata(Buffer.from(hex, 'hex')))};
    } catch (error) {
      return {ok: false, error: String(error.message)};
    }
  });
  process.stdout.write(JSON.stringify(results));
});
