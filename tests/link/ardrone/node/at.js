// Prints the AT commands that the npm ar-drone client would send for a list of calls.
// stdin: a JSON array of [method, ...args] calls on its AtCommandCreator (ref, pcmd, ftrim,
// calibrate, config, ctrl). stdout: a JSON array of the serialised commands, numbered from
// 0 as its UdpControl numbers them.
'use strict';
const AtCommandCreator = require('ar-drone/lib/control/AtCommandCreator');

let input = '';
process.stdin.on('data', (chunk) => { input += chunk; });
process.stdin.on('end', () => {
  const creator = new AtCommandCreator();
  const lines = JSON.parse(input).map(([method, ...args], sequence) =>
    creator[method](...args).serialize(sequence));
  process.stdout.write(JSON.stringify(lines));
});
