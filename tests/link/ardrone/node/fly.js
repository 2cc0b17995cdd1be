// Flies an AR.Drone (the emulator) through the npm ar-drone client's own API: take-off,
// a short move forward, land. argv: AT port, navdata port (both on 127.0.0.1), forward speed.
// stdout: one JSON object {error, events, samples}: `events` are the client's own events
// with their times, `samples` every demo navdata it decoded (with the drone's clock from the
// time option, which it is asked for with general:navdata_options).
'use strict';
const arDrone = require('ar-drone');

const [atPort, navdataPort] = process.argv.slice(2, 4).map(Number);
const forward = Number(process.argv[4]);
const ip = '127.0.0.1';
const client = new arDrone.Client({
  ip: ip,
  udpControl: new arDrone.UdpControl({ip: ip, port: atPort}),
  udpNavdataStream: new arDrone.UdpNavdataStream({ip: ip, port: navdataPort}),
});
const start = Date.now();
const events = [];
const samples = [];

function event(name) {
  events.push({name: name, t_ms: Date.now() - start});
}

function finish(error) {
  clearTimeout(bail);
  process.stdout.write(JSON.stringify({error: error, events: events, samples: samples}));
  process.exit(0);
}

const bail = setTimeout(() => finish('timed out'), 40000);

client.on('navdata', (navdata) => {
  if (!navdata.demo || navdata.time === undefined) {
    return;
  }
  samples.push({
    droneTimeMs: navdata.time,
    flying: navdata.droneState.flying,
    controlState: navdata.demo.controlState,
    batteryPercentage: navdata.demo.batteryPercentage,
    altitudeMeters: navdata.demo.altitudeMeters,
    velocity: navdata.demo.velocity,
  });
});
client.resume();
client.config('general:navdata_options', String((1 << 0) | (1 << 1)));  // demo | time

client.takeoff(() => {
  event('hovering');
  client.front(forward);
  setTimeout(() => {
    client.stop();
    event('stopped');
    client.land(() => {
      event('landed');
      finish(null);
    });
  }, 1500);
});
