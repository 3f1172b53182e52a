// Loads the page in headless Chromium (Debian's /usr/bin/chromium, WebGL2 via SwiftShader),
// waits real seconds, and checks: the wasm loads, the canvas is not blank, training
// progresses (the app writes the step count and mean return into the document title), the
// URL hash holds the settings (a fresh page: partial GAE and the lesson's first step), a hash
// in the link restores them (a lesson step too: a lecturer's link), and "Download .rrd" (through
// `window.pgae.download_rrd()`, what the button calls) saves a recording; the lesson's last
// step (`#lesson=7`) trains plain PPO and partial GAE side by side (`window.pgae.train_both()`,
// what the compare cell's button calls) and both runs progress. With PGAE_WEB_SHOTS=DIR it
// also saves that step at a projector's, a laptop's and a phone's size (1920×1080, 1280×800,
// 390×844) into DIR.
// Usage: node check.mjs http://127.0.0.1:8765/ [seconds] [screenshot.png] [download.rrd]
import { chromium } from "playwright-core";

const url = process.argv[2] ?? "http://127.0.0.1:8765/";
const seconds = Number(process.argv[3] ?? 20);
const shot = process.argv[4];
const rrdPath = process.argv[5];
const fail = (msg) => { console.error("web check FAILED: " + msg); process.exit(1); };

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-quic", "--no-first-run", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
});
try {
  const page = await browser.newPage({ viewport: { width: 1100, height: 900 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });

  const t0 = Date.now();
  await page.goto(url, { waitUntil: "load" });
  await page.waitForFunction(() => document.title.startsWith("pgae · step"), null, { timeout: 30000 })
    .catch(() => fail("the app did not start within 30 s; errors: " + errors.join(" | ")));
  const loadMs = Date.now() - t0;
  console.log(`app running ${loadMs} ms after navigation`);

  // Train for `seconds` of real time, noting when CartPole's mean return (last 20
  // episodes) first reaches 475.
  const step = (t) => Number((/step (\d+)/.exec(t) ?? [0, 0])[1]);
  const ret = (t) => Number((/return ([0-9.]+)/.exec(t) ?? [0, NaN])[1]);
  const first = step(await page.title());
  const tTrain = Date.now();
  let solvedAt = null;
  while (Date.now() - tTrain < seconds * 1000) {
    await page.waitForTimeout(1000);
    if (solvedAt === null && ret(await page.title()) >= 475) solvedAt = (Date.now() - t0) / 1000;
  }
  const title = await page.title();
  const later = step(title);
  console.log(`after ${seconds} s: "${title}" (${((later - first) / seconds).toFixed(0)} steps/s in the page)`);
  console.log(solvedAt === null
    ? `mean return 475 not reached within ${seconds} s`
    : `mean return >= 475 reached ${solvedAt.toFixed(1)} s after navigation`);
  if (!(later > first)) fail(`training did not progress (${first} -> ${later})`);
  if (process.env.PGAE_WEB_REQUIRE_SOLVE === "1" && solvedAt === null) fail("CartPole was not solved in time");

  // Non-blank canvas: sample the rendered pixels through a screenshot of the canvas.
  const png = await page.locator("#pgae_canvas").screenshot(shot ? { path: shot } : {});
  const distinct = await page.evaluate(async (b64) => {
    const img = new Image();
    img.src = "data:image/png;base64," + b64;
    await img.decode();
    const c = new OffscreenCanvas(img.width, img.height);
    const ctx = c.getContext("2d");
    ctx.drawImage(img, 0, 0);
    const d = ctx.getImageData(0, 0, img.width, img.height).data;
    const seen = new Set();
    for (let i = 0; i < d.length; i += 4 * 97) seen.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
    return seen.size;
  }, png.toString("base64"));
  console.log(`canvas: ${distinct} distinct colours sampled`);
  if (distinct < 8) fail("the canvas looks blank");

  const hash = await page.evaluate(() => location.hash);
  console.log(`URL hash: ${hash}`);
  if (!hash.includes("env=CartPole-v1") || !hash.includes("horizon=")) fail("settings are not in the URL hash");
  // A newcomer opens on partial GAE (ε = 16 of T = 32) and the lesson's first step.
  for (const kv of ["horizon=32", "partial=16", "lesson=1"]) {
    if (!hash.includes(kv)) fail(`a fresh page's hash lacks ${kv} (${hash})`);
  }

  // "Download .rrd": the recording of this run so far, saved where the caller asked (the
  // caller decodes it with Rerun's decoder: examples/rrd_summary.rs).
  if (rrdPath) {
    const t = Date.now();
    const [download] = await Promise.all([
      page.waitForEvent("download", { timeout: 30000 }),
      page.evaluate(() => window.pgae.download_rrd()),
    ]).catch((e) => fail("no .rrd download: " + e));
    await download.saveAs(rrdPath);
    const { statSync } = await import("node:fs");
    const bytes = statSync(rrdPath).size;
    console.log(`download: ${download.suggestedFilename()} ${(bytes / 1024).toFixed(0)} KiB in ${Date.now() - t} ms`);
    if (!download.suggestedFilename().endsWith(".rrd") || bytes < 1024) fail("the .rrd download is empty");
    // The page keeps training after a download.
    const before = step(await page.title());
    await page.waitForTimeout(2000);
    if (!(step(await page.title()) > before)) fail("training stopped after the download");
  }

  // A shared link restores its settings.
  const page2 = await browser.newPage();
  await page2.goto(url.replace(/#.*$/, "") + "#env=Pendulum-v1&T=64&eps=16&gamma=0.95&lambda=0.9&seed=3&lesson=3");
  await page2.waitForFunction(() => document.title.startsWith("pgae · step"), null, { timeout: 30000 });
  await page2.waitForTimeout(1500);
  const hash2 = await page2.evaluate(() => location.hash);
  console.log(`restored from link: ${hash2}`);
  for (const kv of ["env=Pendulum-v1", "horizon=64", "partial=16", "gamma=0.95", "gae_lambda=0.9", "seed=3", "lesson=3"]) {
    if (!hash2.includes(kv)) fail(`the link's ${kv} was not restored (${hash2})`);
  }

  // Every step of the lesson, linked from a notebook on plain PPO at T = 64: each loads as
  // that step, and the steps that set up the training run (5 and 7: T = 32, ε = 16) do.
  const stepBase = url.replace(/#.*$/, "") + "#horizon=64&partial=64&lesson=";
  for (let n = 1; n <= 7; n++) {
    const p = await browser.newPage();
    await p.goto(stepBase + n);
    await p.waitForFunction(() => document.title.startsWith("pgae · step"), null, { timeout: 30000 })
      .catch(() => fail(`#lesson=${n}: the app did not start`));
    await p.waitForTimeout(1000);
    const h = await p.evaluate(() => location.hash);
    const trains = n === 5 || n === 7;
    const want = trains ? ["horizon=32", "partial=16"] : ["horizon=64"];
    for (const kv of [`lesson=${n}`, ...want]) {
      if (!h.includes(kv)) fail(`#lesson=${n}: ${kv} expected in ${h}`);
    }
    if (!trains && !/partial=(64|T)(&|$)/.test(h)) fail(`#lesson=${n}: the run's ε changed (${h})`);
    await p.close();
  }
  console.log("each of the 7 lesson steps loads from its link with its setup");

  // The lesson's last step, linked: plain PPO and partial GAE trained side by side.
  const base = url.replace(/#.*$/, "");
  const arms = (t) => {
    const m = /compare plain (\d+) (\S+) partial (\d+) (\S+)/.exec(t);
    return m ? { plain: Number(m[1]), partial: Number(m[3]), text: m[0] } : null;
  };
  const sizes = process.env.PGAE_WEB_SHOTS
    ? [[1920, 1080, "projector"], [1280, 800, "laptop"], [390, 844, "phone"]]
    : [[1100, 900, null]];
  for (const [width, height, name] of sizes) {
    const p3 = await browser.newPage({ viewport: { width, height } });
    await p3.goto(base + "#lesson=7");
    await p3.waitForFunction(() => document.title.startsWith("pgae · step"), null, { timeout: 30000 })
      .catch(() => fail(`#lesson=7 at ${width}×${height}: the app did not start`));
    await p3.evaluate(() => window.pgae.train_both());
    await p3.waitForFunction(() => / compare plain \d+/.test(document.title), null, { timeout: 10000 })
      .catch(() => fail("train_both() started no comparison"));
    const c0 = arms(await p3.title());
    await p3.waitForTimeout(Math.max(6, seconds / 2) * 1000);
    const c1 = arms(await p3.title());
    console.log(`side by side at ${width}×${height}: ${c1.text}`);
    if (!(c1.plain > c0.plain && c1.partial > c0.partial)) fail(`the two runs did not both progress (${c0.text} -> ${c1.text})`);
    if (Math.min(c1.plain, c1.partial) < 0.5 * Math.max(c1.plain, c1.partial)) fail(`one of the two runs starves (${c1.text})`);
    if (name) await p3.locator("#pgae_canvas").screenshot({ path: `${process.env.PGAE_WEB_SHOTS}/lesson7-${name}.png` });
    await p3.close();
  }
  if (errors.length) console.log("console errors (not fatal): " + errors.slice(0, 3).join(" | "));
  console.log("web check passed");
} finally {
  await browser.close();
}
