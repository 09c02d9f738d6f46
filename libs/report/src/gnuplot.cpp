// Running gnuplot on generated scripts (see gnuplot.hpp).
#include "fgmcal/report/gnuplot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <vector>

extern char** environ;

namespace fs = std::filesystem;

namespace fgmcal::report {

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("''") : std::string(1, c);
  return q + "'";
}

std::string text(const std::string& s) {
  std::string q = "\"";
  for (char c : s) {
    if (c == '\n') q += "\\n";
    else if (c == '"' || c == '\\') q += std::string("\\") + c;
    else q += c;
  }
  return q + "\"";
}

namespace {
// Runs argv with stdout and stderr into `log`; returns the exit status (or -1 when it could not start).
int run(const std::vector<std::string>& args, const fs::path& log, const fs::path& cwd) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, STDOUT_FILENO, STDERR_FILENO);
  posix_spawn_file_actions_addopen(&fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  std::vector<std::string> a = args;
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  // The figures' paths are absolute; gnuplot works in the temporary folder, so that
  // nothing it writes by itself lands elsewhere.
  posix_spawn_file_actions_addchdir_np(&fa, cwd.c_str());
  // The scripts are UTF-8 (°, σ, …): gnuplot converts them by the locale's character set, so it
  // runs in C.UTF-8 (in every glibc Debian ships, also a minimal one without the locales package),
  // whatever the caller's locale; a plain C locale makes it warn and drop the characters.
  std::vector<std::string> env_strings;
  for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
    const std::string_view v(*e);
    if (!v.starts_with("LC_ALL=") && !v.starts_with("LC_CTYPE=") && !v.starts_with("LANG=")) env_strings.emplace_back(v);
  }
  env_strings.emplace_back("LC_ALL=C.UTF-8");
  std::vector<char*> envp;
  for (auto& s : env_strings) envp.push_back(s.data());
  envp.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, a[0].c_str(), &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return -1;
  int st = 0;
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}
}  // namespace

Gnuplot::Gnuplot(std::string program) : program_(std::move(program)) {
  std::string tmpl = (fs::temp_directory_path() / "fgmcal-gnuplot-XXXXXX").string();
  if (!mkdtemp(tmpl.data())) throw std::runtime_error("cannot create a temporary folder for gnuplot: " + std::string(std::strerror(errno)));
  dir_ = tmpl;
}

Gnuplot::~Gnuplot() {
  std::error_code ec;
  fs::remove_all(dir_, ec);
}

std::string Gnuplot::data(const std::string& name, const std::string& content) {
  const fs::path p = dir_ / name;
  std::ofstream out(p, std::ios::binary);
  out << content;
  if (!out.flush()) throw std::runtime_error(p.string() + ": cannot write");
  return quoted(p.string());
}

void Gnuplot::figure(const std::string& stem, const std::string& commands, int width_px, int height_px) {
  figures_.push_back({stem, commands, width_px, height_px});
}

std::vector<std::string> Gnuplot::render(const fs::path& out, const std::string& pdf_name) {
  fs::create_directories(out);
  const fs::path abs = fs::absolute(out);
  std::ostringstream script;
  script << "set encoding utf8\n";
  for (const auto& f : figures_) {
    const std::string body = (dir_ / (f.stem + ".gp")).string();
    std::ofstream(body) << "reset\n" << f.commands << "\n";
    script << "set terminal svg size " << f.width << "," << f.height << " dynamic enhanced font 'DejaVu Sans,12' background '#ffffff'\n"
           << "set output " << quoted((abs / (f.stem + ".svg")).string()) << "\nload " << quoted(body) << "\nunset output\n"
           << "set terminal pngcairo size " << f.width << "," << f.height << " enhanced font 'DejaVu Sans,10' background '#ffffff'\n"
           << "set output " << quoted((abs / (f.stem + ".png")).string()) << "\nload " << quoted(body) << "\nunset output\n";
  }
  if (!pdf_name.empty() && !figures_.empty()) {
    // One page a figure, A4 landscape (29.7 × 21 cm).
    script << "set terminal pdfcairo size 29.7cm,21cm enhanced font 'DejaVu Sans,10'\n"
           << "set output " << quoted((abs / pdf_name).string()) << "\n";
    for (const auto& f : figures_) script << "load " << quoted((dir_ / (f.stem + ".gp")).string()) << "\n";
    script << "unset output\n";
  }
  const fs::path sp = dir_ / "report.gp", log = dir_ / "gnuplot.log";
  std::ofstream(sp) << script.str();
  const int rc = run({program_, sp.string()}, log, dir_);
  const std::string text = slurp(log);
  if (rc != 0) {
    throw std::runtime_error(rc < 0 ? program_ + ": cannot start (is gnuplot-nox installed?)"
                                    : program_ + " failed (exit " + std::to_string(rc) + "):\n" + text);
  }
  std::vector<std::string> warnings;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.find("warning") != std::string::npos || line.find("Warning") != std::string::npos) warnings.push_back(line);
  return warnings;
}

}  // namespace fgmcal::report
