// Opens Rerun's own web viewer (served by `rerun --serve-web`) in headless Chromium, waits
// for the recording to load, and saves a screenshot.
// Usage: node rerun-shot.mjs VIEWER_URL OUT.png [seconds] [width] [height]
import { chromium } from "playwright-core";

const [url, out] = process.argv.slice(2, 4);
const seconds = Number(process.argv[4] ?? 25);
const width = Number(process.argv[5] ?? 1800);
const height = Number(process.argv[6] ?? 1150);
if (!url || !out) { console.error("usage: node rerun-shot.mjs VIEWER_URL OUT.png [seconds]"); process.exit(2); }
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--no-first-run", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
});
try {
  const page = await browser.newPage({ viewport: { width, height } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(url, { waitUntil: "load" });
  await page.waitForTimeout(seconds * 1000);
  await page.screenshot({ path: out });
  console.log(`wrote ${out}` + (errors.length ? ` (page errors: ${errors.slice(0, 3).join(" | ")})` : ""));
} finally {
  await browser.close();
}
