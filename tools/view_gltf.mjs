// Render a GLB the way a user's glTF viewer shows it: three.js in headless Chromium, screenshot to PNG.
// usage: node tools/view_gltf.mjs IN.glb OUT.png [--size 768] [--chromium /usr/bin/chromium]
// Needs `npm install three playwright-core` (run from that folder, or set NODE_PATH) and Debian's chromium.
import { createServer } from "node:http";
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import path from "node:path";

const require = createRequire(process.cwd() + "/");
const { chromium } = require("playwright-core");
const threeRoot = path.resolve(path.dirname(require.resolve("three")), "..");
const threeVersion = JSON.parse(readFileSync(path.join(threeRoot, "package.json"))).version;

const args = process.argv.slice(2);
const option = (name, fallback) => (args.includes(name) ? args[args.indexOf(name) + 1] : fallback);
const [input, output] = args.filter((a, i) => !a.startsWith("--") && !(i > 0 && args[i - 1].startsWith("--")));
const size = Number(option("--size", "768"));
const executablePath = option("--chromium", "/usr/bin/chromium");

const page = `<!doctype html><html><body style="margin:0;background:#202020">
<script type="importmap">{"imports":{"three":"/three/build/three.module.js","three/addons/":"/three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setSize(${size}, ${size});
document.body.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x202020);
scene.add(new THREE.AmbientLight(0xffffff, 0.25));
const light = new THREE.DirectionalLight(0xffffff, 2.5);
light.position.set(1, 2, 3);
scene.add(light);
new GLTFLoader().load("/model.glb", (gltf) => {
  const root = gltf.scene;
  let tangents = false;
  root.traverse((o) => { if (o.isMesh && o.geometry.attributes.tangent) tangents = true; });
  const box = new THREE.Box3().setFromObject(root);
  const centre = box.getCenter(new THREE.Vector3());
  const radius = box.getSize(new THREE.Vector3()).length() / 2;
  const camera = new THREE.PerspectiveCamera(35, 1, radius / 100, radius * 100);
  camera.position.copy(centre).add(new THREE.Vector3(0.9, 0.7, 1.6).normalize().multiplyScalar(radius * 3.2));
  camera.lookAt(centre);
  scene.add(root);
  renderer.render(scene, camera);
  window.viewerDone = { tangents };
}, undefined, (error) => { window.viewerDone = { error: String(error) }; });
</script></body></html>`;

const server = createServer((request, response) => {
  const url = decodeURIComponent(request.url.split("?")[0]);
  try {
    if (url === "/") return response.end(page);
    if (url === "/model.glb") return response.end(readFileSync(input));
    if (url.startsWith("/three/")) {
      response.setHeader("Content-Type", "text/javascript");
      return response.end(readFileSync(path.join(threeRoot, url.slice(7))));
    }
  } catch (error) {}
  response.statusCode = 404;
  response.end();
});
await new Promise((resolve) => server.listen(0, "127.0.0.1", resolve));
const browser = await chromium.launch({
  executablePath,
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"],
});
try {
  const tab = await browser.newPage({ viewport: { width: size, height: size } });
  await tab.goto(`http://127.0.0.1:${server.address().port}/`);
  await tab.waitForFunction(() => window.viewerDone, null, { timeout: 60000 });
  const done = await tab.evaluate(() => window.viewerDone);
  if (done.error) throw new Error(done.error);
  await tab.locator("canvas").screenshot({ path: output });
  console.log(`${output}: rendered by three.js ${threeVersion} (TANGENT attribute used: ${done.tangents})`);
} finally {
  await browser.close();
  server.close();
}
