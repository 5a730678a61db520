// Events per second over a sliding window, as seen by the page (not the server's figure).
export class RateMeter {
  constructor(windowMs = 2000) {
    this.windowMs = windowMs;
    this.times = [];
    this.firstMs = null;
  }

  tick(nowMs = performance.now()) {
    if (this.firstMs === null) this.firstMs = nowMs;
    this.times.push(nowMs);
    this.prune_(nowMs);
  }

  // Over the full window once it has been counting that long, so a stopped stream decays to 0.
  rate(nowMs = performance.now()) {
    this.prune_(nowMs);
    if (this.firstMs === null) return 0;
    const span = Math.min(this.windowMs, nowMs - this.firstMs);
    if (span < 200) return 0;
    return (this.times.length * 1000) / span;
  }

  prune_(nowMs) {
    const oldest = nowMs - this.windowMs;
    let drop = 0;
    while (drop < this.times.length && this.times[drop] < oldest) drop++;
    if (drop > 0) this.times.splice(0, drop);
  }
}
