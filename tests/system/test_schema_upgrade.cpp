// Upgrades lose nothing. tests/fixtures/schema/vK holds the database that the code of schema
// version K wrote (its last commit, named in vK/fixture.json) when its pipeline ran on a small
// simulated mission, beside the archive it wrote (tools/fixtures/make-schema-fixtures.sh).
// Each opens with the current store, migrates, and keeps its history: the ingest days and
// counts, the scalar and Euler records and the product records, as the old code read them.
// The current services then run on it: they accept the archive as theirs (nothing read again,
// nothing doubled, no archive changed), fail no unit and bring every product up to date. A
// database of a newer version is refused with a clear message and left untouched.
#include <gtest/gtest.h>

#include <SQLiteCpp/Database.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>

#include "../support/services.hpp"
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/pipeline/euler.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/pipeline/products.hpp"
#include "fgmcal/pipeline/scalar.hpp"
#include "fgmcal/products/writer.hpp"
#include "fgmcal/store/store.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using namespace fgmcal;
using nlohmann::json;

namespace {

const fs::path kFixtures = fs::path(FGMCAL_SOURCE_DIR) / "tests" / "fixtures" / "schema";

// What an old database holds, read with SQL alone (the columns every version has).
struct Held {
  std::map<std::string, std::pair<json, bool>> ingest;  // date → counts, complete
  std::map<std::string, json> scalar, euler;            // date / segment start → record
  std::map<std::string, std::pair<long, long>> products;  // date → calibration version, rows
};

Held read_raw(const fs::path& db) {
  SQLite::Database d(db.string(), SQLite::OPEN_READONLY);
  Held h;
  SQLite::Statement i(d, "SELECT date, counts_json, complete FROM ingest_day");
  while (i.executeStep()) h.ingest[i.getColumn(0).getString()] = {json::parse(i.getColumn(1).getString()), i.getColumn(2).getInt() != 0};
  SQLite::Statement s(d, "SELECT date, record_json FROM scalar_day");
  while (s.executeStep()) h.scalar[s.getColumn(0).getString()] = json::parse(s.getColumn(1).getString());
  SQLite::Statement e(d, "SELECT start_utc, record_json FROM euler_segment");
  while (e.executeStep()) h.euler[e.getColumn(0).getString()] = json::parse(e.getColumn(1).getString());
  SQLite::Statement p(d, "SELECT date, calibration_version, rows FROM product");
  while (p.executeStep()) h.products[p.getColumn(0).getString()] = {p.getColumn(1).getInt64(), p.getColumn(2).getInt64()};
  return h;
}

std::string sha_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  const std::string b((std::istreambuf_iterator<char>(in)), {});
  return sha256::of(b);
}

// "v7" and the like (appended: GCC 12 warns falsely on "literal" + std::to_string).
std::string tagged(const char* prefix, long k) {
  std::string s = prefix;
  s += std::to_string(k);
  return s;
}

std::vector<int> fixture_versions() {
  std::vector<int> v;
  for (int k = 1; k < store::kSchemaVersion; ++k)
    if (fs::exists(kFixtures / tagged("v", k) / "fixture.json")) v.push_back(k);
  return v;
}

}  // namespace

TEST(SchemaUpgrade, FixturesCoverEveryEarlierVersion) {
  const auto v = fixture_versions();
  for (int k = 1; k < store::kSchemaVersion; ++k)
    EXPECT_TRUE(std::find(v.begin(), v.end(), k) != v.end()) << "no fixture of schema version " << k;
}

TEST(SchemaUpgrade, EveryEarlierVersionMigratesAndKeepsItsHistory) {
  for (const int k : fixture_versions()) {
    SCOPED_TRACE(tagged("schema version ", k));
    const fs::path fx = kFixtures / tagged("v", k);
    const json manifest = json::parse(std::ifstream(fx / "fixture.json"));
    ASSERT_EQ(manifest["schema_version"], k);
    const fs::path work = fs::temp_directory_path() / tagged("fgmcal-test-schema-v", k);
    fs::remove_all(work);
    fs::create_directories(work / "archive");
    fs::create_directories(work / "spool");
    fs::copy_file(fx / "fgmcal.db", work / "fgmcal.db");
    for (const auto& [name, sha] : manifest["archive_sha256"].items()) {
      fs::copy_file(kFixtures / manifest["archive"].get<std::string>() / name, work / "archive" / name);
      ASSERT_EQ(sha_of(work / "archive" / name), sha.get<std::string>()) << name;
    }
    const Held before = read_raw(work / "fgmcal.db");
    {
      SQLite::Database d((work / "fgmcal.db").string(), SQLite::OPEN_READONLY);
      ASSERT_EQ(d.execAndGet("PRAGMA user_version").getInt(), k);
    }
    ASSERT_FALSE(before.ingest.empty());
    ASSERT_FALSE(before.products.empty()) << "the old pipeline made products";

    // Opened (migrated) by the current store: the same history through the current API.
    {
      store::Store s((work / "fgmcal.db").string());
      EXPECT_EQ(s.schema_version(), store::kSchemaVersion);
      for (const auto& d : s.ingest_days()) {
        ASSERT_TRUE(before.ingest.count(d.date)) << d.date;
        EXPECT_EQ(d.counts, before.ingest.at(d.date).first) << d.date;
        EXPECT_EQ(d.complete, before.ingest.at(d.date).second) << d.date;
      }
      EXPECT_EQ(s.ingest_days().size(), before.ingest.size());
      for (const auto& r : s.scalar_days()) EXPECT_EQ(r.record, before.scalar.at(r.date)) << r.date;
      EXPECT_EQ(s.scalar_days().size(), before.scalar.size());
      for (const auto& r : s.euler_segments()) EXPECT_EQ(r.record, before.euler.at(r.start_utc)) << r.start_utc;
      EXPECT_EQ(s.euler_segments().size(), before.euler.size());
      for (const auto& p : s.products()) {
        ASSERT_TRUE(before.products.count(p.date)) << p.date;
        EXPECT_EQ(std::make_pair(static_cast<long>(p.calibration_version), static_cast<long>(p.rows)),
                  before.products.at(p.date)) << p.date;
      }
    }

    // The current services on it: nothing read again or doubled, no unit failed, every product up to date.
    config::Config c = test::local_config(kFixtures, work, test::Sockets::inproc);
    c.validate();
    zmq::context_t ctx;
    pipeline::Ingest ingest(c, &ctx);
    pipeline::Scalar scalar(c, &ctx);
    pipeline::Euler euler(c, &ctx);
    pipeline::Products products(c, &ctx);
    store::Store db(c.paths.database, store::Store::Mode::read_only);
    products::Writer watcher(c);
    const auto deadline = std::chrono::steady_clock::now() + 180s;
    bool settled = false;
    while (!settled && std::chrono::steady_clock::now() < deadline) {
      for (pipeline::Service* s : std::initializer_list<pipeline::Service*>{&ingest, &scalar, &euler, &products}) s->step(5ms);
      const auto ps = db.products();
      settled = ps.size() == before.ingest.size() && db.failures().empty() && watcher.plan(db, "", "", true).empty() &&
                std::all_of(ps.begin(), ps.end(), [](const auto& p) { return fs::exists(p.path); });
    }
    EXPECT_TRUE(settled) << db.products().size() << " products, " << db.failures().size() << " failures";
    for (const auto& f : db.failures()) ADD_FAILURE() << f.kind << " " << f.unit << ": " << f.reason;
    for (const auto& d : db.ingest_days()) EXPECT_EQ(d.counts, before.ingest.at(d.date).first) << d.date << " after the services ran";
    for (const auto& [name, sha] : manifest["archive_sha256"].items())
      EXPECT_EQ(sha_of(work / "archive" / name), sha.get<std::string>()) << name << " changed";
    fs::remove_all(work);
  }
}

TEST(SchemaUpgrade, ADatabaseOfANewerVersionIsRefusedUntouched) {
  const fs::path work = fs::temp_directory_path() / "fgmcal-test-schema-newer";
  fs::remove_all(work);
  fs::create_directories(work);
  const fs::path db = work / "fgmcal.db";
  { store::Store s(db.string()); }
  {
    SQLite::Database d(db.string(), SQLite::OPEN_READWRITE);
    d.exec(tagged("PRAGMA user_version = ", store::kSchemaVersion + 1));
    d.exec("PRAGMA wal_checkpoint(TRUNCATE)");
  }
  const std::string before = sha_of(db);
  config::Config c = test::local_config(kFixtures, work, test::Sockets::inproc);
  zmq::context_t ctx;
  try {
    pipeline::Scalar refused(c, &ctx);
    ADD_FAILURE() << "a service opened a database of a newer schema";
  } catch (const std::exception& e) {
    const std::string m = e.what();
    std::string want = tagged("schema version ", store::kSchemaVersion + 1);
    want += " is newer than this program's ";
    want += std::to_string(store::kSchemaVersion);
    EXPECT_NE(m.find(want), std::string::npos) << m;
    EXPECT_NE(m.find(db.string()), std::string::npos) << m;
  }
  EXPECT_EQ(sha_of(db), before) << "the newer database was changed";
  fs::remove_all(work);
}
