// The SQLite store: schema and migrations, records, cursors, read-only access.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>

#include "fgmcal/store/store.hpp"

using namespace fgmcal::store;

namespace {
std::string fresh(const std::string& name) {
  const auto p = std::filesystem::temp_directory_path() / ("fgmcal-test-" + name + ".db");
  for (const char* ext : {"", "-wal", "-shm"}) std::filesystem::remove(p.string() + ext);
  return p.string();
}
}  // namespace

TEST(Store, CreatesAndMigratesToTheCurrentSchema) {
  const std::string path = fresh("store-schema");
  {
    Store s(path);
    EXPECT_EQ(s.schema_version(), kSchemaVersion);
  }
  Store again(path);  // reopening runs no migration twice
  EXPECT_EQ(again.schema_version(), kSchemaVersion);
  SQLite::Database raw(path, SQLite::OPEN_READONLY);
  EXPECT_EQ(raw.execAndGet("PRAGMA journal_mode").getString(), "wal");
}

// Services starting together open (and the first creates) one database: every one of them
// opens it, whatever the interleaving (a new file switched to WAL while others open it).
TEST(Store, ProcessesOpeningANewDatabaseTogetherAllSucceed) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "fgmcal-test-store-together";
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (int round = 0; round < 10; ++round) {
    const std::string db = (dir / ("r" + std::to_string(round) + ".db")).string();
    std::vector<pid_t> kids;
    for (int k = 0; k < 6; ++k) {
      const pid_t pid = fork();
      if (pid == 0) {
        try {
          Store s(db);
          _exit(s.schema_version() == kSchemaVersion ? 0 : 2);
        } catch (...) {
          _exit(1);
        }
      }
      kids.push_back(pid);
    }
    for (const pid_t pid : kids) {
      int st = 0;
      ASSERT_EQ(waitpid(pid, &st, 0), pid);
      EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << "round " << round << ": a process could not open " << db;
    }
  }
  fs::remove_all(dir);
}

TEST(Store, RefusesANewerSchema) {
  const std::string path = fresh("store-newer");
  {
    Store s(path);
  }
  {
    SQLite::Database raw(path, SQLite::OPEN_READWRITE);
    raw.exec("PRAGMA user_version = 99");
  }
  EXPECT_THROW(Store s(path), StoreError);
  EXPECT_THROW(Store s(path, Store::Mode::read_only), StoreError);
}

TEST(Store, RecordsReplaceAndListInOrder) {
  Store s(fresh("store-records"));
  s.put_scalar({"2023-11-21", {{"date", "2023-11-21"}, {"usable", true}, {"rms_nT", 0.11}}, "0.1.0", "abc", ""});
  s.put_scalar({"2023-11-20", {{"date", "2023-11-20"}, {"usable", true}, {"rms_nT", 0.12}}, "0.1.0", "abc", ""});
  s.put_scalar({"2023-11-20", {{"date", "2023-11-20"}, {"usable", false}, {"rms_nT", 0.5}}, "0.1.0", "def", ""});
  const auto days = s.scalar_days();
  ASSERT_EQ(days.size(), 2u);
  EXPECT_EQ(days[0].date, "2023-11-20");
  EXPECT_FALSE(days[0].record["usable"].get<bool>());  // the later computation replaced the earlier one
  EXPECT_EQ(days[0].config_hash, "def");
  EXPECT_EQ(s.scalar_days("2023-11-21").size(), 1u);
  EXPECT_FALSE(s.scalar("2023-11-22"));

  nlohmann::json res = {{"model", {{"N", {{"n", 10}, {"mean", 0.1}, {"std", 0.4}, {"rms", 0.41}}}}}};
  s.put_euler({"2023-11-20T00:00:00Z", "2023-11-21T00:00:00Z", {{"usable", true}, {"euler_deg", {89.93, 55.33, 0.41}}},
               res, "0.1.0", "abc", ""});
  const auto seg = s.euler_segments();
  ASSERT_EQ(seg.size(), 1u);
  EXPECT_DOUBLE_EQ(seg[0].record["euler_deg"][1].get<double>(), 55.33);
  EXPECT_DOUBLE_EQ(seg[0].residuals["model"]["N"]["rms"].get<double>(), 0.41);

  // Versions count per day from 1, one per distinct set of inputs.
  const long v1 = s.product_version("2023-11-20", "f1", {{"scalar", 1}});
  const long v2 = s.product_version("2023-11-20", "f1", {{"scalar", 1}});
  const long v3 = s.product_version("2023-11-20", "f2", {{"scalar", 2}});
  const long w1 = s.product_version("2023-11-21", "f2", {{"scalar", 2}});
  EXPECT_EQ(v1, 1);
  EXPECT_EQ(v2, 1);
  EXPECT_EQ(v3, 2);
  EXPECT_EQ(w1, 1);
  // File versions (ICD §7.3 VV) count within a baseline: inputs without one are baseline 1.
  const long v4 = s.product_version("2023-11-20", "f3", {{"scalar", 3}, {"baseline", 2}});
  const long v5 = s.product_version("2023-11-20", "f4", {{"scalar", 4}, {"baseline", 2}});
  EXPECT_EQ(v4, 3);
  EXPECT_EQ(s.file_version("2023-11-20", v1), 1);
  EXPECT_EQ(s.file_version("2023-11-20", v3), 2);
  EXPECT_EQ(s.file_version("2023-11-20", v4), 1);
  EXPECT_EQ(s.file_version("2023-11-20", v5), 2);
  EXPECT_EQ(s.file_version("2023-11-21", w1), 1);
  EXPECT_EQ(s.file_version("2023-11-21", 7), 0);  // not recorded
  s.put_product({"2023-11-20", "/x/p.cdf", v1, 86400, "", "ab12", {{{"kind", "cdf"}, {"path", "/x/p.cdf"}}}});
  EXPECT_EQ(s.products().at(0).calibration_version, v1);
  EXPECT_EQ(s.products().at(0).sha256, "ab12");
  EXPECT_EQ(s.products().at(0).files.at(0).at("kind"), "cdf");
}

// The services' plans read revisions and angles without the records: the same as the full reads.
TEST(Store, RevisionsAndAnglesAgreeWithTheRecords) {
  Store s(fresh("store-revisions"));
  s.put_scalar({"2023-11-21", {{"date", "2023-11-21"}, {"usable", true}}, "0.1.0", "abc", "", 7});
  s.put_scalar({"2023-11-20", {{"date", "2023-11-20"}, {"usable", true}}, "0.1.0", "abc", "", 5});
  s.put_euler({"2023-11-20T00:00:00Z", "2023-11-21T00:00:00Z", {{"usable", true}, {"euler_deg", {89.93, 55.33, 0.41}}},
               {}, "0.1.0", "abc", "", 9});
  s.put_euler({"2023-11-21T00:00:00Z", "2023-11-22T00:00:00Z", {{"usable", false}, {"euler_deg", nullptr}, {"reason", "x"}},
               {}, "0.1.0", "abc", "", 11});
  const auto days = s.scalar_days();
  const auto rev = s.scalar_revisions();
  ASSERT_EQ(rev.size(), days.size());
  for (std::size_t k = 0; k < rev.size(); ++k) {
    EXPECT_EQ(rev[k].key, days[k].date);
    EXPECT_EQ(rev[k].source_revision, days[k].source_revision);
    EXPECT_EQ(rev[k].revision, days[k].revision);
  }
  EXPECT_EQ(rev[0].source_revision, 5);
  const auto segs = s.euler_segments();
  const auto erev = s.euler_revisions();
  ASSERT_EQ(erev.size(), segs.size());
  for (std::size_t k = 0; k < erev.size(); ++k) {
    EXPECT_EQ(erev[k].key, segs[k].start_utc);
    EXPECT_EQ(erev[k].source_revision, segs[k].source_revision);
    EXPECT_EQ(erev[k].revision, segs[k].revision);
  }
  // The index of the segments (what a curve's window reads, no record parsed) agrees with the records.
  const auto index = s.euler_segment_index();
  ASSERT_EQ(index.size(), segs.size());
  for (std::size_t k = 0; k < index.size(); ++k) {
    EXPECT_EQ(index[k].start_utc, segs[k].start_utc);
    EXPECT_EQ(index[k].end_utc, segs[k].end_utc);
    EXPECT_EQ(index[k].usable, segs[k].record.at("usable").get<bool>());
    EXPECT_EQ(index[k].source_revision, segs[k].source_revision);
    EXPECT_EQ(index[k].revision, segs[k].revision);
  }
  EXPECT_TRUE(index[0].usable);
  EXPECT_FALSE(index[1].usable);
  // The ingest days without their counts: the same days, revisions and completeness, nothing parsed.
  s.put_ingest_day({"2023-11-20", {{"fgm", {{"valid", 86400}}}}, {{"crc", 2}}, true, "", 0});
  s.put_ingest_day({"2023-11-21", {{"fgm", {{"valid", 100}}}}, nlohmann::json::object(), false, "", 0});
  const auto full = s.ingest_days(), light = s.ingest_days("", "", false);
  ASSERT_EQ(full.size(), 2u);
  ASSERT_EQ(light.size(), full.size());
  for (std::size_t k = 0; k < full.size(); ++k) {
    EXPECT_EQ(light[k].date, full[k].date);
    EXPECT_EQ(light[k].complete, full[k].complete);
    EXPECT_EQ(light[k].revision, full[k].revision);
    EXPECT_TRUE(light[k].counts.is_null());
    EXPECT_FALSE(full[k].counts.is_null());
  }
  EXPECT_TRUE(full[0].complete);
  const auto angles = s.euler_angles();  // the usable segment only
  ASSERT_EQ(angles.size(), 1u);
  EXPECT_EQ(angles[0].start_utc, "2023-11-20T00:00:00Z");
  EXPECT_EQ(angles[0].end_utc, "2023-11-21T00:00:00Z");
  EXPECT_DOUBLE_EQ(angles[0].euler_deg[1], 55.33);
}

TEST(Store, CursorsAndReadOnlyAccessWhileWriting) {
  const std::string path = fresh("store-cursor");
  Store w(path);
  EXPECT_FALSE(w.cursor("scalar", "last_day"));
  w.set_cursor("scalar", "last_day", "2023-11-20");
  w.set_cursor("scalar", "last_day", "2023-11-21");
  Store r(path, Store::Mode::read_only);
  EXPECT_EQ(*r.cursor("scalar", "last_day"), "2023-11-21");
  w.put_ingest_day({"2023-11-20", {{"FGM", {{"valid", 86400}}}}, {{"crc", 1}}, true, ""});
  const auto d = r.ingest_days();  // the reader sees the committed write (WAL)
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].counts["FGM"]["valid"].get<int>(), 86400);
  EXPECT_THROW(r.set_cursor("x", "y", "z"), SQLite::Exception);  // read-only
}

TEST(Store, PeriodogramsAndIndexFiles) {
  Store s(fresh("store-periodogram"));
  s.put_periodogram({"alpha", 40, 52.1, 14.2, 1e-5, ""});
  s.put_periodogram({"alpha", 41, 52.3, 14.5, 1e-5, ""});
  ASSERT_EQ(s.periodograms().size(), 1u);
  EXPECT_EQ(s.periodograms()[0].n, 41);
  s.put_index_file({"/x/dst2311.txt", "Kyoto WDC Dst", 720, nlohmann::json::array({"line 3: bad"}), "1@2", ""});
  ASSERT_EQ(s.index_files().size(), 1u);
  EXPECT_EQ(s.index_files()[0].problems.size(), 1u);
}

TEST(Store, InversionsAreReplacedPerNameAndPeriod) {
  const std::string path = fresh("store-inversion");
  Store s(path);
  InversionRecord r;
  r.name = "24a";
  r.period_start = "2023-11-01";
  r.period_end = "2024-02-01";
  r.euler_deg = {89.93, 55.33, 0.41};
  r.sigma_arcsec = {0.6, 0.5, 0.55};
  r.converged = true;
  r.iterations = 6;
  r.n_values = 167770;
  r.shc_file = "/data/invert-24a/model.shc";
  r.report = {{"converged", true}, {"misfit", {{"MSS-1", {{"B_r", {{"n", 9593}}}}}}}};
  r.software_version = "fgmcal test";
  s.put_inversion(r);
  r.euler_deg[2] = 0.42;  // the same run again: replaces the record
  s.put_inversion(r);
  r.name = "24b";
  r.period_start = "2024-03-01";
  r.period_end = "2024-04-18";
  s.put_inversion(r);
  const auto all = s.inversions();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].name, "24a");
  EXPECT_DOUBLE_EQ(all[0].euler_deg[2], 0.42);
  EXPECT_DOUBLE_EQ(all[0].sigma_arcsec[1], 0.5);
  EXPECT_EQ(all[0].report["misfit"]["MSS-1"]["B_r"]["n"], 9593);
  EXPECT_FALSE(all[0].computed_utc.empty());
  EXPECT_EQ(s.inversions("2024-01-01", "").size(), 1u);  // by the period's start
}
