// Replays files through a fuzz harness without libFuzzer: every file named on
// the command line (folders: every file in them) is one input. Used by the
// test suite on the seed corpus and on tests/fuzz/regressions.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  std::size_t n = 0;
  for (int i = 1; i < argc; ++i) {
    std::vector<fs::path> files;
    if (fs::is_directory(argv[i])) {
      for (const auto& e : fs::recursive_directory_iterator(argv[i]))
        if (e.is_regular_file()) files.push_back(e.path());
    } else if (fs::exists(argv[i])) {
      files.emplace_back(argv[i]);
    }
    for (const auto& f : files) {
      std::ifstream in(f, std::ios::binary);
      const std::vector<std::uint8_t> b((std::istreambuf_iterator<char>(in)), {});
      LLVMFuzzerTestOneInput(b.data(), b.size());
      ++n;
    }
  }
  std::printf("%zu inputs replayed\n", n);
  return 0;
}
