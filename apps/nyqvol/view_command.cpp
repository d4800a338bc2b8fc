#include "view_command.h"

#include "cli_common.h"
#include "view/view_assets.h"
#include "view/view_session.h"

#include <nyqvol/core/io.h>
#include <nyqvol/render/target_snr.h>
#include <nyqvol/theory/presets.h>

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <functional>
#include <mutex>
#include <random>
#include <thread>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

extern char** environ;

namespace nyqvol::app {

void addViewCommand(CLI::App& app, ViewArgs& a) {
  CLI::App* cmd = app.add_subcommand(
      "view", "Explore a volume in the browser: a local server renders what the page asks for (Ctrl-C stops it)");
  addSceneOptions(cmd, a.scene, "512x512");
  cmd->add_option("--sampling", a.policy.sampling,
                  "The quality refined to: uniform (--step), global or adaptive (--oversample)")
      ->check(CLI::IsMember({"uniform", "global", "adaptive"}))
      ->capture_default_str();
  cmd->add_option("--target-snr", a.targetSnr, "Or refine to the plan predicted to reach this SNR in dB")
      ->check(CLI::Range(0.1, kMaxTargetSnrDb));
  cmd->add_option("--step", a.policy.stepVoxels, "Uniform step in voxels")->capture_default_str();
  cmd->add_option("--oversample", a.policy.oversampling, "Adaptive: oversampling factor q")->capture_default_str();
  cmd->add_flag("--no-estimate", a.noEstimate, "Start without the error estimate (a pilot render at twice the step)");
  cmd->add_option("--threads", a.threads, kThreadsHelp)->capture_default_str();
  cmd->add_option("--max-samples", a.maxSamples, kMaxSamplesHelp)->capture_default_str();
  cmd->add_option("--host", a.host, "Address to listen on (only this machine by default)")->capture_default_str();
  cmd->add_option("--port", a.port, "Port to listen on (0: any free port; the address printed names it)")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  cmd->add_flag("--no-open", a.noOpen, "Do not open a browser (xdg-open); only print the address");
}

namespace {

/// Columns of the samples-per-ray map (rows by the aspect): each is a traceRay() of its own.
constexpr int kSampleMapColumns = 48;

/// 128 random bits as 32 hex digits: the address's secret.
std::string randomToken() {
  std::random_device device;
  std::string token;
  char hex[9];
  for (int i = 0; i < 4; ++i) {
    std::snprintf(hex, sizeof hex, "%08x", unsigned(device()));
    token += hex;
  }
  return token;
}

/// Waits for SIGINT, SIGTERM or SIGHUP (blocked in every thread, so they come here) and stops the
/// server; before the server exists, ends the program (nothing is written, nothing to clean up).
class SignalWatcher {
 public:
  SignalWatcher() {
    sigemptyset(&mSet);
    for (const int s : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&mSet, s);
    pthread_sigmask(SIG_BLOCK, &mSet, &mPrevious);  // threads made from now on inherit it
    mThread = std::thread([this] { watch(); });
  }
  ~SignalWatcher() {
    mDone = true;
    mThread.join();
    pthread_sigmask(SIG_SETMASK, &mPrevious, nullptr);
  }
  SignalWatcher(const SignalWatcher&) = delete;
  SignalWatcher& operator=(const SignalWatcher&) = delete;
  void onSignal(std::function<void()> stop) {
    const std::lock_guard<std::mutex> lock(mMutex);
    mStop = std::move(stop);
  }
  int signal() const { return mSignal; }

 private:
  void watch() {
    const timespec tick{0, 100'000'000};
    while (!mDone) {
      const int s = sigtimedwait(&mSet, nullptr, &tick);
      if (s <= 0) continue;
      mSignal = s;
      const std::lock_guard<std::mutex> lock(mMutex);
      if (!mStop) std::_Exit(128 + s);
      mStop();
      return;
    }
  }
  sigset_t mSet{}, mPrevious{};
  std::atomic<bool> mDone{false};
  std::atomic<int> mSignal{0};
  std::mutex mMutex;
  std::function<void()> mStop;
  std::thread mThread;
};

/// Starts xdg-open on the address, its output discarded; says so on stderr when it cannot.
void openBrowser(const std::string& url) {
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigmask(&attr, &none);  // the browser must not inherit the blocked signals
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK);
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  posix_spawn_file_actions_addopen(&files, 0, "/dev/null", O_RDONLY,
                                   0);  // a text-mode browser must not take the terminal
  posix_spawn_file_actions_addopen(&files, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_adddup2(&files, 1, 2);
  std::string program = "xdg-open", address = url;
  char* argv[] = {program.data(), address.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "xdg-open", &files, &attr, argv, environ);
  posix_spawn_file_actions_destroy(&files);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) {
    std::fprintf(stderr, "nyqvol view: cannot start xdg-open (%s): open the address above in a browser\n",
                 std::strerror(rc));
    return;
  }
  std::thread([pid] {
    int status = 0;
    waitpid(pid, &status, 0);
  }).detach();
}

const char* mimeType(const std::string& name) {
  if (name.size() > 3 && name.compare(name.size() - 3, 3, ".js") == 0) return "text/javascript; charset=utf-8";
  if (name.size() > 4 && name.compare(name.size() - 4, 4, ".css") == 0) return "text/css; charset=utf-8";
  return "text/html; charset=utf-8";
}

void sendError(httplib::Response& res, int status, const std::string& what) {
  res.status = status;
  res.set_content(what + "\n", "text/plain; charset=utf-8");
}

/// Runs `body`, answering 400 with the message for a request that cannot be served.
void guarded(httplib::Response& res, const std::function<void()>& body) {
  try {
    body();
  } catch (const BadRequest& e) {
    sendError(res, 400, e.what());
  } catch (const InputError& e) {
    sendError(res, 400, e.what());
  } catch (const std::invalid_argument& e) {
    sendError(res, 400, e.what());
  }
}

}  // namespace

namespace {

/// The page and its files, under /TOKEN/.
void addPageRoutes(httplib::Server& server, const std::string& prefix) {
  const auto asset = [](const std::string& name) {
    return [name](const httplib::Request&, httplib::Response& res) {
      const ViewAsset* a = findViewAsset(name);
      if (!a) return sendError(res, 404, "not found");
      res.set_content(reinterpret_cast<const char*>(a->data), a->size, mimeType(name));
    };
  };
  server.Get(prefix, asset("index.html"));
  server.Get(prefix + "index\\.html", asset("index.html"));
  server.Get(prefix + "view\\.js", asset("view.js"));
  server.Get(prefix + "view\\.css", asset("view.css"));
}

/// The page's questions: the scene, a preset, a frame, the samples per ray and the command line.
void addApiRoutes(httplib::Server& server, const std::string& prefix, ViewSession& session,
                  const nlohmann::ordered_json& scene) {
  server.Get(prefix + "api/scene", [scene](const httplib::Request&, httplib::Response& res) {
    res.set_content(scene.dump(), "application/json");
  });
  server.Get(prefix + "api/preset", [](const httplib::Request& req, httplib::Response& res) {
    guarded(res, [&] {
      const std::string name = req.get_param_value("name");
      const std::vector<std::string> presets = transferFunctionPresets();
      if (std::find(presets.begin(), presets.end(), name) == presets.end())
        return sendError(res, 404, "no preset '" + name + "'");
      const std::string path = resolveTransferFunction(name).string();
      res.set_content(TransferFunction::parse(readFile(path), path).toJson(), "application/json");
    });
  });
  server.Post(prefix + "api/render", [&session](const httplib::Request& req, httplib::Response& res) {
    guarded(res, [&] {
      const FrameRequest request = parseFrameRequest(req.body);
      const std::optional<Frame> frame = session.render(request, session.begin());
      if (!frame) {  // a newer request took over: nothing to show
        res.status = 204;
        return;
      }
      res.set_header("X-Nyqvol-Stats", frame->stats.dump());
      res.set_header("Cache-Control", "no-store");
      res.set_content(frame->png, "image/png");
    });
  });
  server.Post(prefix + "api/samples", [&session](const httplib::Request& req, httplib::Response& res) {
    guarded(res, [&] {
      const FrameRequest request = parseFrameRequest(req.body);
      const std::optional<nlohmann::ordered_json> map = session.sampleMap(request, kSampleMapColumns, session.begin());
      if (!map) {
        res.status = 204;
        return;
      }
      res.set_content(map->dump(), "application/json");
    });
  });
  server.Post(prefix + "api/command", [&session](const httplib::Request& req, httplib::Response& res) {
    guarded(res, [&] {
      res.set_content(session.commandLine(parseFrameRequest(req.body), "nyqvol"), "text/plain; charset=utf-8");
    });
  });
}

/// Every request must start with /TOKEN/: others are refused (403) before any route runs.
void configureServer(httplib::Server& server, const std::string& prefix) {
  server.set_pre_routing_handler([prefix](const httplib::Request& req, httplib::Response& res) {
    if (req.path.compare(0, prefix.size(), prefix) == 0) return httplib::Server::HandlerResponse::Unhandled;
    sendError(res, 403, "forbidden: the address lacks the viewer's token");
    return httplib::Server::HandlerResponse::Handled;
  });
  server.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr e) {
    std::string what = "internal error";
    try {
      if (e) std::rethrow_exception(e);
    } catch (const std::exception& x) {
      what += std::string(": ") + x.what();
    } catch (...) {
    }
    sendError(res, 500, what);
  });
  server.set_payload_max_length(std::size_t(1) << 20);
  // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, which would let a second viewer share a
  // port in use and take half of the first one's connections (refused: it lacks their token).
  server.set_socket_options([](socket_t socket) {
    const int yes = 1;
    setsockopt(socket, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
}

nlohmann::ordered_json sceneJson(const ViewSession& session, const ViewArgs& a) {
  nlohmann::ordered_json j = session.describe();
  j["sampling"] = {{"sampling", a.targetSnr ? "target" : a.policy.sampling},
                   {"target_snr", a.targetSnr.value_or(30.0)},
                   {"step", a.policy.stepVoxels},
                   {"oversampling", a.policy.oversampling},
                   {"estimate", !a.noEstimate}};
  return j;
}

RenderOptions baseOptions(const ViewArgs& a) {
  RenderOptions o;
  o.execution.threads = a.threads;
  o.execution.maxSamples = a.maxSamples;
  try {
    o.step = parseStepPolicy(a.policy);
    validate(o);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--") + e.what());
  }
  return o;
}

}  // namespace

int runView(const ViewArgs& a) {
  SignalWatcher signals;          // first: every thread made after it leaves the signals to the watcher
  std::signal(SIGPIPE, SIG_IGN);  // a browser closing a connection must not end the server
  if (!a.scene.camera.empty())
    throw UsageError(
        "--camera: the viewer orbits the volume (--view, --up, --projection, --fov); a camera file is not taken");
  ViewSession session(loadScene(a.scene), a.scene, baseOptions(a));
  const nlohmann::ordered_json scene = sceneJson(session, a);
  const std::string token = randomToken(), prefix = "/" + token + "/";
  httplib::Server server;
  configureServer(server, prefix);
  addPageRoutes(server, prefix);
  addApiRoutes(server, prefix, session, scene);
  const int port = a.port == 0 ? server.bind_to_any_port(a.host) : (server.bind_to_port(a.host, a.port) ? a.port : -1);
  if (port <= 0)
    throw InputError("--host " + a.host + " --port " + std::to_string(a.port) + ": cannot listen there (in use?)");
  const std::string url = "http://" + a.host + ":" + std::to_string(port) + prefix;
  std::printf("%s\n", url.c_str());
  std::fflush(stdout);
  std::fprintf(stderr, "nyqvol view: serving '%s' at the address above; Ctrl-C stops\n", a.scene.volume.path.c_str());
  if (!a.noOpen) openBrowser(url);
  std::atomic<bool> listening{true};
  signals.onSignal([&server, &session, &listening] {
    session.cancelAll();
    // stop() does nothing before listen_after_bind() runs: a signal at once waits for it (or its end).
    while (!server.is_running() && listening) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    server.stop();
  });
  server.listen_after_bind();
  listening = false;
  signals.onSignal(nullptr);
  if (signals.signal() != 0) std::fprintf(stderr, "nyqvol view: stopped (%s)\n", strsignal(signals.signal()));
  return 0;
}

}  // namespace nyqvol::app
