// Rendering to a target SNR (nyqvol/render/target_snr.h): pilot ladders at a reduced resolution,
// the error model SNR(x) = SNR(x0) - 10 p log10(x / x0) with the order p measured, and a cost
// model from the pilots' sample and ray counts and fixed costs per sample and per ray.
#include <nyqvol/render/target_snr.h>

#include "render/plan/error_estimate.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <stdexcept>

namespace nyqvol {

namespace {

/// The policy families the planner chooses from; x is the step (uniform) or 1 / q.
enum class Family { Uniform, Global, Adaptive };
/// The families explored: a global plan is one uniform step (eq. 13's for its q), so the uniform
/// exploration stands for it (the same images at the same cost; see globalCandidate()).
constexpr std::array<Family, 2> kExplored = {Family::Uniform, Family::Adaptive};

/// The ladders sit on the lattice x = 2^k; the first of each family at k = 0 (steps 1/2, 1 and 2:
/// coarse, so it is cheap).
constexpr int kFirstK = 0;
int latticeK(double x) { return int(std::lround(std::log2(x))); }
/// Lattice points a family moves finer at most per ladder.
constexpr int kMaxFinerMove = 2;
/// The plans the planner may choose: x from kMinX (a uniform ladder's x/2 stays on the fast
/// integrator) to kMaxX.
constexpr double kMinX = 2.0 * kFastMinStepVoxels;
constexpr double kMaxX = 64.0;
/// Ladders per family at most.
constexpr int kMaxRounds = 4;
/// A family whose first prediction costs more than this times the cheapest first prediction is not
/// refined (nor chosen).
constexpr double kPruneFactor = 2.0;
/// Smallest order the model extrapolates with (a flatter error moves the step too far).
constexpr double kMinOrder = 0.25;

/// One pilot ladder: the norms and the pilot-resolution sample counts at x/2, x and 2x.
struct Ladder {
  double x = 0.0;
  LadderNorms norms;
  std::array<double, 3> samples{};
  double raysHit = 0.0;  ///< at x
  double snrDb() const { return ladderSnrDb(norms); }
  double order() const { return std::max(std::log2(ladderRatio(norms)), kMinOrder); }
  /// The SNR the model predicts at x2 (exact at x).
  double snrAt(double x2) const { return snrDb() - 10.0 * order() * std::log10(x2 / x); }
  /// The x where the model reaches `aimDb`, clamped to the plans allowed.
  double xFor(double aimDb) const {
    const double s = snrDb();
    const double x2 = std::isfinite(s) ? x * std::pow(10.0, (s - aimDb) / (10.0 * order())) : 4.0 * x;
    return std::clamp(x2, kMinX, kMaxX);
  }
  /// Samples at x2 by the local power law of the counts (the half of the ladder x2 lies in).
  double samplesAt(double x2) const {
    const double lo = x2 < x ? samples[0] : samples[1], hi = x2 < x ? samples[1] : samples[2];
    const double c = (lo > 0.0 && hi > 0.0) ? std::clamp(std::log2(lo / hi), 0.0, 3.0) : 1.0;
    return samples[1] * std::pow(x / x2, c);
  }
};

struct Planner {
  const RayCaster& caster;
  const Camera& camera;
  RenderOptions pilot;
  int pilotWidth, pilotHeight;
  double pixelScale;  ///< full-resolution pixels per pilot pixel
  int renders = 0;
  std::uint64_t samples = 0;

  StepPolicy policyAt(Family f, double x) const {
    const double minStep = std::visit([](const auto& p) { return minStepOf(p); }, pilot.step);
    switch (f) {
      case Family::Uniform: return UniformStep{x};
      case Family::Global: return GlobalNyquistStep{1.0 / x, minStep};
      default: {
        AdaptiveStep a = adaptiveBase();
        a.oversampling = 1.0 / x;
        return a;
      }
    }
  }
  AdaptiveStep adaptiveBase() const {
    if (const auto* a = std::get_if<AdaptiveStep>(&pilot.step)) return *a;
    return AdaptiveStep{};
  }
  template <class P>
  static double minStepOf(const P& p) {
    if constexpr (std::is_same_v<P, UniformStep> || std::is_same_v<P, PreintegratedStep>)
      return kDefaultMinStepVoxels;
    else
      return p.minStepVoxels;
  }
  static double sampleCost(Family f) { return f == Family::Adaptive ? kAdaptiveSampleCost : kUniformSampleCost; }
  static double rayCost(Family f) { return f == Family::Adaptive ? kAdaptiveRayCost : kUniformRayCost; }

  /// The pilot of family f at x = 2^k, rendered once: ladders on the lattice share two of their
  /// three renders with the next ladder up or down.
  const RayCaster::Result& pilotAt(Family f, int k) {
    const auto key = std::make_pair(int(f), k);
    auto it = mPilots.find(key);
    if (it != mPilots.end()) return it->second;
    RenderOptions o = pilot;
    o.step = policyAt(f, std::exp2(k));
    RayCaster::Result r = caster.render(camera, pilotWidth, pilotHeight, o);
    samples += r.stats.samples;
    ++renders;
    return mPilots.emplace(key, std::move(r)).first->second;
  }

  /// The ladder at x = 2^k: pilots at 2^(k-1), 2^k and 2^(k+1).
  Ladder ladder(Family f, int k) {
    Ladder l;
    l.x = std::exp2(k);
    const RayCaster::Result &fine = pilotAt(f, k - 1), &mid = pilotAt(f, k), &coarse = pilotAt(f, k + 1);
    l.samples = {double(fine.stats.samples), double(mid.stats.samples), double(coarse.stats.samples)};
    l.raysHit = double(mid.stats.raysHit);
    l.norms = ladderNorms(fine.image, mid.image, coarse.image);
    return l;
  }
  std::map<std::pair<int, int>, RayCaster::Result> mPilots;

  TargetCandidate candidate(Family f, const Ladder& l, double x, int rounds) const {
    TargetCandidate c;
    c.step = policyAt(f, x);
    c.predictedSnrDb = l.snrAt(x);
    c.order = l.order();
    c.predictedSamples = l.samplesAt(x) * pixelScale;
    c.predictedCost = c.predictedSamples * sampleCost(f) + l.raysHit * pixelScale * rayCost(f);
    c.pilotRounds = rounds;
    return c;
  }

  /// The uniform candidate as a global plan: q = s(1) / s, s(1) the global step at q = 1 (a
  /// one-pixel render resolves it); the same samples and cost.
  TargetCandidate globalCandidate(const TargetCandidate& uniform) {
    RenderOptions o = pilot;
    o.step = policyAt(Family::Global, 1.0);
    const double s1 = caster.render(camera, 1, 1, o).stats.stepVoxels;
    ++renders;
    TargetCandidate c = uniform;
    const double q = s1 / std::get<UniformStep>(uniform.step).stepVoxels;
    c.step = policyAt(Family::Global, 1.0 / q);
    c.pilotRounds = 0;
    return c;
  }

  /// A family's first, coarse ladder (at kFirstX) and the candidate it predicts.
  struct Exploration {
    Family family;
    Ladder last;
    TargetCandidate candidate;
  };
  Exploration first(Family f, double aimDb) {
    Exploration e{f, ladder(f, kFirstK), {}};
    e.candidate = candidate(f, e.last, e.last.xFor(aimDb), 1);
    return e;
  }
  /// Ladders at the lattice point nearest the predicted plan until the plan lies within a factor
  /// sqrt 2 of the last one's x (kMaxRounds in all).
  void refine(Exploration& e, double aimDb) {
    int rounds = e.candidate.pilotRounds;
    double x = e.last.xFor(aimDb);
    while (rounds < kMaxRounds && latticeK(x) != latticeK(e.last.x)) {
      // Finer by at most kMaxFinerMove lattice steps at once: a coarse ladder's order is often low
      // (far from the asymptote) and overshoots, and a ladder too fine costs more than the way there.
      e.last = ladder(e.family, std::max(latticeK(x), latticeK(e.last.x) - kMaxFinerMove));
      ++rounds;
      x = e.last.xFor(aimDb);
    }
    e.candidate = candidate(e.family, e.last, x, rounds);
  }
};

Family familyOf(const StepPolicy& p) {
  if (std::holds_alternative<UniformStep>(p)) return Family::Uniform;
  if (std::holds_alternative<GlobalNyquistStep>(p)) return Family::Global;
  return Family::Adaptive;
}

double xOf(const StepPolicy& p) {
  if (const auto* u = std::get_if<UniformStep>(&p)) return u->stepVoxels;
  if (const auto* g = std::get_if<GlobalNyquistStep>(&p)) return 1.0 / g->oversampling;
  return 1.0 / std::get<AdaptiveStep>(p).oversampling;
}

}  // namespace

void checkTargetSnr(double targetDb) {
  if (!(targetDb > 0.0 && targetDb <= kMaxTargetSnrDb)) {
    char text[64];
    std::snprintf(text, sizeof text, "%g", targetDb);
    throw std::invalid_argument(std::string("target SNR ") + text + " dB: must be a number above 0 and at most " +
                                std::to_string(int(kMaxTargetSnrDb)));
  }
}

std::pair<int, int> pilotSize(int width, int height) {
  const auto side = [](int n) { return std::min(n, std::max(32, (n + 7) / 8)); };
  return {side(width), side(height)};
}

std::string targetPlanName(const StepPolicy& plan) {
  char text[64];
  if (const auto* u = std::get_if<UniformStep>(&plan))
    std::snprintf(text, sizeof text, "uniform step %.4g", u->stepVoxels);
  else
    std::snprintf(text, sizeof text, "%s q %.4g", stepPolicyName(plan).c_str(), 1.0 / xOf(plan));
  return text;
}

namespace {

/// Each family's first ladder; those within kPruneFactor of the cheapest refined; the cheapest
/// refined one rendered, its estimate read from its last ladder (within kKeepFactor of the plan).
TargetResult planAndRender(Planner& planner, const RayCaster& caster, const Camera& camera, int width, int height,
                           const RenderOptions& base, double targetDb) {
  TargetResult out;
  out.targetDb = targetDb;
  const double aim = targetDb + kTargetMarginDb;
  std::vector<Planner::Exploration> explored;
  double cheapest = std::numeric_limits<double>::infinity();
  for (const Family f : kExplored) {
    explored.push_back(planner.first(f, aim));
    cheapest = std::min(cheapest, explored.back().candidate.predictedCost);
  }
  const Planner::Exploration* best = nullptr;
  for (Planner::Exploration& e : explored) {
    if (e.candidate.predictedCost > kPruneFactor * cheapest) continue;
    planner.refine(e, aim);
    if (!best || e.candidate.predictedCost < best->candidate.predictedCost) best = &e;
  }
  for (const Planner::Exploration& e : explored) out.candidates.push_back(e.candidate);
  out.candidates.insert(out.candidates.begin() + 1, planner.globalCandidate(out.candidates[0]));
  const double x = xOf(best->candidate.step);
  out.plan = best->candidate.step;
  out.estimatedSnrDb = best->last.snrAt(x);
  out.order = best->last.order();
  out.passes = std::max(1, best->candidate.pilotRounds - 1);  // the ladders after the coarse first one
  RenderOptions final = base;
  final.step = out.plan;
  final.estimateError = false;
  out.result = caster.render(camera, width, height, final);
  out.result.stats.estimatedSnrDb = out.estimatedSnrDb;
  return out;
}

}  // namespace

TargetResult renderToTarget(const RayCaster& caster, const Camera& camera, int width, int height,
                            const RenderOptions& base, double targetDb) {
  checkTargetSnr(targetDb);
  validate(base);
  const auto start = std::chrono::steady_clock::now();
  const auto [pw, ph] = pilotSize(width, height);
  RenderOptions pilot = base;
  pilot.estimateError = false;
  pilot.execution.progress = nullptr;
  Planner planner{caster, camera, pilot, pw, ph, double(width) * height / (double(pw) * ph), 0, 0, {}};
  TargetResult out = planAndRender(planner, caster, camera, width, height, base, targetDb);
  out.pilotRenders = planner.renders;
  out.pilotWidth = pw;
  out.pilotHeight = ph;
  out.pilotSamples = planner.samples;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.pilotSeconds = out.seconds - out.result.stats.setupSeconds - out.result.stats.renderSeconds;
  out.result.stats.estimateSeconds = out.pilotSeconds;
  return out;
}

nlohmann::ordered_json targetJson(const TargetResult& r) {
  nlohmann::ordered_json j;
  j["target_db"] = r.targetDb;
  j["plan"] = targetPlanName(r.plan);
  j["mode"] = stepPolicyName(r.plan);
  if (familyOf(r.plan) == Family::Uniform)
    j["step_voxels"] = xOf(r.plan);
  else
    j["oversampling"] = 1.0 / xOf(r.plan);
  j["estimated_snr_db"] = r.estimatedSnrDb;
  j["order"] = r.order;
  j["passes"] = r.passes;
  j["pilot_renders"] = r.pilotRenders;
  j["pilot_size"] = {r.pilotWidth, r.pilotHeight};
  j["pilot_samples"] = r.pilotSamples;
  j["pilot_seconds"] = r.pilotSeconds;
  j["seconds"] = r.seconds;
  nlohmann::ordered_json candidates = nlohmann::ordered_json::array();
  for (const TargetCandidate& c : r.candidates)
    candidates.push_back({{"plan", targetPlanName(c.step)},
                          {"predicted_snr_db", c.predictedSnrDb},
                          {"order", c.order},
                          {"predicted_samples", c.predictedSamples},
                          {"predicted_cost", c.predictedCost},
                          {"pilot_rounds", c.pilotRounds}});
  j["candidates"] = candidates;
  return j;
}

}  // namespace nyqvol
