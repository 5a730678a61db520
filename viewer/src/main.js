// ego3dpose viewer: the page served by ego3dposed on its WebSocket port (docs/protocol.md).
// It shows the live 3D skeleton, both network input frames with the 2D estimates, and the
// server's status, and reconnects by itself when the daemon restarts.
import { Connection, websocketUrl } from './connection.js';
import { EyeViews } from './eyes.js';
import { RateMeter } from './rate.js';
import { SkeletonView } from './scene3d.js';
import { skeletonFromHello } from './skeleton.js';
import { StatusPanel } from './status.js';

const PANEL_REFRESH_MS = 250;

function main() {
  const url = websocketUrl(window.location);
  const panel = new StatusPanel(document);
  const eyes = new EyeViews(document.getElementById('eyes'));
  let view = null;
  try {
    view = new SkeletonView(document.getElementById('canvas3d'));
  } catch (err) {
    panel.showBanner(`3D view unavailable: ${err.message || err} (WebGL needed)`);
  }

  const upright = document.getElementById('upright');
  if (view) {
    view.setUpright(upright.checked);
    upright.addEventListener('change', () => view.setUpright(upright.checked));
  }

  const poseRate = new RateMeter();
  const frameRate = new RateMeter();
  const counts = { poses: 0, frames: 0 };
  let skeleton = null;
  let lastPose = null;
  let open = false;

  // The skeleton is live only while connected and the last pose was valid.
  const updateStale = () => {
    const reason = !lastPose ? null : !open ? 'disconnected' : lastPose.valid === false ? 'no signal' : null;
    if (view) view.setGreyed(reason !== null);
    panel.setStale(reason);
  };

  const connection = new Connection(url, {
    onState(s) {
      panel.setConnection(s);
      open = s.state === 'open';
      eyes.setStale(!open);
      if (!open) panel.clearServer();
      updateStale();
    },
    onMessage(msg) {
      switch (msg.type) {
        case 'hello':
          if (msg.protocol !== 1) panel.showBanner(`server speaks protocol ${msg.protocol}; this page knows 1`);
          skeleton = skeletonFromHello(msg);
          if (view) view.setSkeleton(skeleton);
          updateStale();
          panel.setServer(msg.server);
          break;
        case 'pose':
          counts.poses++;
          poseRate.tick();
          lastPose = msg;
          if (view) view.setPose(msg);
          panel.setPose(msg);
          updateStale();
          break;
        case 'frame':
          counts.frames++;
          frameRate.tick();
          eyes.show(msg, skeleton);
          break;
        case 'status':
          panel.setStatus(msg);
          break;
        case 'error':
          panel.setServerError(msg);
          break;
        default:
          break;  // pong, and types newer than this page (the protocol's compatible additions)
      }
    },
  });

  setInterval(() => panel.setRates(poseRate.rate(), frameRate.rate()), PANEL_REFRESH_MS);
  panel.setEndpoint(url);

  // Hooks for tests (tests/viewer/test_viewer.mjs) and for poking at the page from the console.
  window.ego3dposeViewer = {
    get connected() { return connection.connected; },
    get poses() { return counts.poses; },
    get frames() { return counts.frames; },
    get lastPose() { return lastPose; },
    skeletonPositions: () => (view ? view.drawnPositions() : []),
    imagesShown: () => eyes.shownCount(),
  };

  connection.start();
}

main();
