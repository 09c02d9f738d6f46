// Exactly-once ingest and failure isolation, with the services driven in
// process: the same pass delivered twice, a database write-locked past the
// busy timeout while a batch commits, an append that was never committed (a
// crash), an implausible time tag, and a day whose archive is missing. Each
// was a reproduced defect; each is checked against the packets that exist.
#include <gtest/gtest.h>

#include <SQLiteCpp/Database.h>
#include <zmq_addon.hpp>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <span>
#include <thread>

#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/bus/bus.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/pipeline/rebuild.hpp"
#include "fgmcal/pipeline/scalar.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using namespace fgmcal;

namespace {

struct Counts {
  telemetry::ReaderStats stats;
  std::uint64_t valid(telemetry::Apid a) const { return stats.of(a).valid; }
};

// What a file (or folder) holds, read by a fresh reader.
Counts inspect(const fs::path& p) {
  telemetry::PacketReader r;
  telemetry::read_paths({p.string()}, r);
  return {r.stats()};
}

std::vector<std::uint8_t> read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void write_all(const fs::path& p, const std::vector<std::uint8_t>& b) {
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// Steps the services until `done` holds or the time-out passes.
template <class P>
bool run_until(std::vector<pipeline::Service*> services, P done, std::chrono::seconds limit = 120s) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    for (auto* s : services) s->step(5ms);
    if (done()) return true;
  }
  return false;
}

class IngestReliability : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    nlohmann::json sc = test::no_faults();
    sc = {{"faults", sc}, {"swarm", {{"enabled", false}}}};
    sim_ = test::run_sim("ingest-reliability", 2, 0.5, 31, sc);
  }
  void SetUp() override {
    work_ = sim_ / ("work-" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(work_);
    c_ = test::local_config(sim_, work_, test::Sockets::inproc);
    c_.ingest.idle_complete_s = 0.5;
    fs::create_directories(c_.paths.spool);
  }
  fs::path day_file(int k) const { return sim_ / "telemetry" / (k == 0 ? "MSS1A_TM_20231120.bin" : "MSS1A_TM_20231121.bin"); }
  fs::path archive(const std::string& date) const { return fs::path(c_.paths.archive) / ("MSS1A_" + date + ".bin"); }
  // Ingests the spool until its newest day is complete; returns the days, having checked that
  // the implausible packets in it made none: one day (2023-11-20), its archive alone, and the
  // time cursor within it. The total of the rejects as `time` is in `time_rejects`.
  std::vector<store::IngestDay> ingest_expecting_only_the_real_day(std::uint64_t& time_rejects) {
    pipeline::Ingest ingest(c_, &ctx_);
    store::Store db(c_.paths.database, store::Store::Mode::read_only);
    EXPECT_TRUE(run_until({&ingest}, [&] {
      const auto d = db.ingest_days();
      return !d.empty() && d.back().complete;
    }));
    const auto days = db.ingest_days();
    EXPECT_EQ(days.size(), 1u);
    EXPECT_EQ(days.empty() ? "" : days[0].date, "2023-11-20");
    for (const auto& e : fs::directory_iterator(c_.paths.archive)) EXPECT_EQ(e.path().filename().string(), "MSS1A_2023-11-20.bin");
    const double max_time = std::stod(db.cursor("ingest", "max_time").value_or("0"));
    EXPECT_LT(max_time, time::TaiTime::parse_iso_utc("2023-11-22").seconds_since_1958());
    time_rejects = 0;
    for (const auto& d : days)
      if (d.rejected.contains("time")) time_rejects += d.rejected["time"].get<std::uint64_t>();
    return days;
  }
  static fs::path sim_;
  fs::path work_;
  config::Config c_;
  zmq::context_t ctx_;
};
fs::path IngestReliability::sim_;

}  // namespace

TEST_F(IngestReliability, TheSamePassTwiceAndALockedDatabaseGiveEachPacketOnce) {
  const Counts truth = inspect(day_file(0));
  ASSERT_GT(truth.valid(telemetry::Apid::fgm), 40000u);
  pipeline::Ingest ingest(c_, &ctx_);
  // Another process holds the write lock longer than the busy timeout (5 s) while the first batch commits.
  SQLite::Database locker(c_.paths.database, SQLite::OPEN_READWRITE);
  locker.exec("BEGIN EXCLUSIVE");
  fs::copy_file(day_file(0), fs::path(c_.paths.spool) / "a_pass.bin");
  fs::copy_file(day_file(0), fs::path(c_.paths.spool) / "b_pass_resent.bin");
  ingest.step(5ms);  // the batch fails to commit and is undone
  EXPECT_FALSE(fs::exists(archive("2023-11-20")) && fs::file_size(archive("2023-11-20")) > 0)
      << "an append whose transaction failed is cut back";
  locker.exec("COMMIT");
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  ASSERT_TRUE(run_until({&ingest}, [&] {
    const auto d = db.ingest_days();
    return !d.empty() && d.front().complete && db.cursor("ingest", "offset:b_pass_resent.bin").has_value() &&
           std::stoull(*db.cursor("ingest", "offset:b_pass_resent.bin")) == fs::file_size(day_file(0));
  }));
  // The archive holds each packet once, and the day's counts say where the copies went.
  const Counts a = inspect(archive("2023-11-20"));
  for (telemetry::Apid id : telemetry::kAllApids) {
    EXPECT_EQ(a.valid(id), truth.valid(id)) << telemetry::apid_name(id);
    EXPECT_EQ(a.stats.of(id).duplicates, 0u);
  }
  const auto day = db.ingest_days().front();
  EXPECT_EQ(day.counts["FGM"]["valid"].get<std::uint64_t>(), truth.valid(telemetry::Apid::fgm));
  EXPECT_EQ(day.counts["FGM"]["duplicates"].get<std::uint64_t>(), truth.valid(telemetry::Apid::fgm));
  // A locked database is no unit's failure: nothing stays recorded against a unit.
  EXPECT_TRUE(db.failures().empty());
}

TEST_F(IngestReliability, AnAppendThatWasNeverCommittedIsCutBackAtStart) {
  const Counts truth = inspect(day_file(0));
  {
    pipeline::Ingest ingest(c_, &ctx_);
    fs::copy_file(day_file(0), fs::path(c_.paths.spool) / "a.bin");
    store::Store db(c_.paths.database, store::Store::Mode::read_only);
    ASSERT_TRUE(run_until({&ingest}, [&] { return db.cursor("ingest", "offset:a.bin").value_or("0") == std::to_string(fs::file_size(day_file(0))); }));
  }
  // A crash between the append and its transaction: the archive has octets the store never committed.
  const auto committed = fs::file_size(archive("2023-11-20"));
  {
    std::ofstream out(archive("2023-11-20"), std::ios::binary | std::ios::app);
    const auto b = read_all(day_file(0));
    out.write(reinterpret_cast<const char*>(b.data()), 50000);
  }
  pipeline::Ingest restarted(c_, &ctx_);
  EXPECT_EQ(fs::file_size(archive("2023-11-20")), committed);
  // The same pass again, under another name: nothing is added.
  fs::copy_file(day_file(0), fs::path(c_.paths.spool) / "c.bin");
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  ASSERT_TRUE(run_until({&restarted}, [&] { return db.cursor("ingest", "offset:c.bin").value_or("0") == std::to_string(fs::file_size(day_file(0))); }));
  EXPECT_EQ(fs::file_size(archive("2023-11-20")), committed);
  EXPECT_EQ(inspect(archive("2023-11-20")).valid(telemetry::Apid::fgm), truth.valid(telemetry::Apid::fgm));
}

TEST_F(IngestReliability, AnImplausibleTimeTagCreatesNoDayAndMovesNothing) {
  // One CRC-valid CDSM packet dated 2094 in the middle of a real pass.
  auto bytes = read_all(day_file(0));
  telemetry::Packet p;
  std::size_t pos = 0;
  telemetry::DecodeResult r;
  for (int k = 0; k < 1000; ++k) {  // some way into the file
    r = telemetry::decode(std::span(bytes.data() + pos, bytes.size() - pos), p);
    ASSERT_EQ(r.status, telemetry::DecodeStatus::ok);
    pos += r.octets;
  }
  p.time.coarse += 70u * 365u * 86400u;
  std::vector<std::uint8_t> bad;
  telemetry::encode(p, bad);
  bytes.insert(bytes.begin() + static_cast<std::ptrdiff_t>(pos), bad.begin(), bad.end());
  write_all(fs::path(c_.paths.spool) / "pass.bin", bytes);
  std::uint64_t rejected = 0;
  ingest_expecting_only_the_real_day(rejected);
  EXPECT_EQ(rejected, 1u);
}

// The attack that moved the time cursor for good: a file of its own, 60 packets dated 17 years
// ahead (inside mission_end, consistent among themselves, so no jump within the batch). Nothing
// is measured later than the wall clock: every one is rejected as `time` (ingest.max_future_s),
// no day is made for it and no cursor moves.
TEST_F(IngestReliability, AFileDatedYearsAheadOfTheWallClockIsRejectedWhole) {
  const auto bytes = read_all(day_file(0));
  std::vector<std::uint8_t> future;
  std::size_t pos = 0;
  for (int k = 0; k < 60; ++k) {
    telemetry::Packet p;
    const auto r = telemetry::decode(std::span(bytes.data() + pos, bytes.size() - pos), p);
    ASSERT_EQ(r.status, telemetry::DecodeStatus::ok);
    pos += r.octets;
    p.time.coarse += 17u * 365u * 86400u;
    telemetry::encode(p, future);
  }
  ASSERT_LT(time::TaiTime::parse_iso_utc("2040-11-01").seconds_since_1958(),
            time::TaiTime::parse_iso_utc(c_.ingest.mission_end).seconds_since_1958())
      << "the packets are inside the mission window: only the wall clock refuses them";
  write_all(fs::path(c_.paths.spool) / "a-future.bin", future);
  write_all(fs::path(c_.paths.spool) / "pass.bin", bytes);
  std::uint64_t rejected = 0;
  ingest_expecting_only_the_real_day(rejected);
  EXPECT_EQ(rejected, 60u) << "the future packets are counted where the history can show them";
}

// Idle completion (replays) must not complete a day whose spool file is failing: the attack
// left a day complete at 61,680 of its 86,377 packets. Half a day is read; the day's archive
// then cannot be appended to (a folder in its place) while the rest arrives; however long the
// spool is idle the day stays incomplete, and once the cause is gone it completes whole.
TEST_F(IngestReliability, IdleCompletionWaitsForAFailingSpoolFile) {
  const auto bytes = read_all(day_file(0));
  const fs::path spooled = fs::path(c_.paths.spool) / "pass.bin";
  write_all(spooled, {bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(bytes.size() / 2)});
  pipeline::Ingest ingest(c_, &ctx_);
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  ingest.step(5ms);
  ASSERT_EQ(db.ingest_days().size(), 1u);
  ASSERT_FALSE(db.ingest_days()[0].complete) << "half a day read at once, before the spool could be idle";
  const fs::path hidden = work_ / "hidden.bin";
  fs::rename(archive("2023-11-20"), hidden);
  fs::create_directory(archive("2023-11-20"));
  write_all(spooled, bytes);
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(6 * c_.ingest.idle_complete_s + 2);
  run_until({&ingest}, [&] { return std::chrono::steady_clock::now() > until; });
  ASSERT_FALSE(db.failures().empty());
  EXPECT_EQ(db.failures()[0].kind, "spool");
  EXPECT_FALSE(db.ingest_days()[0].complete) << "a day whose input is failing was completed as idle";
  fs::remove(archive("2023-11-20"));
  fs::rename(hidden, archive("2023-11-20"));
  ASSERT_TRUE(run_until({&ingest}, [&] { return db.ingest_days()[0].complete; }, 60s));
  EXPECT_TRUE(db.failures().empty());
  EXPECT_EQ(inspect(archive("2023-11-20")).valid(telemetry::Apid::fgm), inspect(day_file(0)).valid(telemetry::Apid::fgm));
}

// A file's identity is its content, not its name: the attack re-delivered a file under its name
// with a gap filled in its middle, and ingest read on from the old offset (the gap's packets
// never ingested, the rest counted as duplicates). The first delivery lacks a fifth of the day;
// the second, under the same name, is the whole day: the archive ends with every packet once,
// and the history's count of valid FGM packets is the file's.
TEST_F(IngestReliability, AFileDeliveredAgainWithAGapFilledIsReadForWhatIsNew) {
  const auto bytes = read_all(day_file(0));
  std::size_t pos = 0, cut_from = 0, cut_to = 0;
  while (pos < bytes.size() && cut_to == 0) {
    telemetry::Packet p;
    const auto r = telemetry::decode(std::span(bytes.data() + pos, bytes.size() - pos), p);
    ASSERT_EQ(r.status, telemetry::DecodeStatus::ok);
    if (cut_from == 0 && pos >= bytes.size() * 2 / 5) cut_from = pos;
    if (pos >= bytes.size() * 3 / 5) cut_to = pos;
    pos += r.octets;
  }
  ASSERT_GT(cut_to, cut_from);
  std::vector<std::uint8_t> gapped(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut_from));
  gapped.insert(gapped.end(), bytes.begin() + static_cast<std::ptrdiff_t>(cut_to), bytes.end());
  const fs::path spooled = fs::path(c_.paths.spool) / "pass.bin";
  write_all(spooled, gapped);
  pipeline::Ingest ingest(c_, &ctx_);
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  ASSERT_TRUE(run_until({&ingest}, [&] {
    const auto d = db.ingest_days();
    return !d.empty() && d.back().complete;
  }));
  const auto fgm = telemetry::Apid::fgm;
  const std::uint64_t whole = inspect(day_file(0)).valid(fgm);
  ASSERT_LT(inspect(archive("2023-11-20")).valid(fgm), whole * 9 / 10);
  write_all(spooled, bytes);  // delivered again: the same name, the gap filled
  auto valid_in_history = [&] { return db.ingest_days()[0].counts["FGM"]["valid"].get<std::uint64_t>(); };
  ASSERT_TRUE(run_until({&ingest}, [&] { return valid_in_history() == whole; }, 60s)) << valid_in_history() << " of " << whole;
  const Counts archived = inspect(archive("2023-11-20"));
  EXPECT_EQ(archived.valid(fgm), whole);
  EXPECT_EQ(archived.stats.of(fgm).duplicates, 0u) << "no packet is archived twice";
}

TEST_F(IngestReliability, ADayThatFailsHoldsBackNoOtherDayAndIsDoneWhenTheCauseIsGone) {
  pipeline::Ingest ingest(c_, &ctx_);
  pipeline::Scalar scalar(c_, &ctx_);
  fs::copy_file(day_file(0), fs::path(c_.paths.spool) / "a.bin");
  fs::copy_file(day_file(1), fs::path(c_.paths.spool) / "b.bin");
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  ASSERT_TRUE(run_until({&ingest}, [&] {
    const auto d = db.ingest_days();
    return d.size() == 2 && d[0].complete && d[1].complete;
  }));
  // The first day's archive goes missing (a disk fault, an operator): its calibration fails.
  const fs::path hidden = work_ / "hidden.bin";
  fs::rename(archive("2023-11-20"), hidden);
  ASSERT_TRUE(run_until({&scalar}, [&] { return db.scalar("2023-11-21").has_value() && !db.failures().empty(); }));
  EXPECT_FALSE(db.scalar("2023-11-20").has_value());
  // The day fails, and (calibration.model = spline) so does each curve window that holds it.
  std::vector<store::UnitFailure> f;
  for (const auto& x : db.failures()) {
    if (x.kind == "scalar_day") {
      f.push_back(x);
    } else {
      EXPECT_EQ(x.kind, "scalar_curve") << x.unit;
      EXPECT_EQ(x.unit.substr(0, 10), "2023-11-20") << x.unit;
    }
  }
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].kind, "scalar_day");
  EXPECT_EQ(f[0].unit, "2023-11-20");
  EXPECT_NE(f[0].reason.find("MSS1A_2023-11-20.bin"), std::string::npos) << f[0].reason;
  EXPECT_GE(f[0].attempts, 1);
  // The cause is gone: the day is done by itself (after its back-off) and the failure cleared.
  fs::rename(hidden, archive("2023-11-20"));
  ASSERT_TRUE(run_until({&scalar}, [&] { return db.scalar("2023-11-20").has_value() && db.failures().empty(); }, 60s));
  EXPECT_TRUE(db.scalar("2023-11-20")->record["usable"].get<bool>());
}

// A spool file is read to its end in one round when it arrived whole (not written within the
// last second), and keeps the tail of a packet cut in two while it is still being written.
TEST_F(IngestReliability, AWholeFileIsReadInOneStepAndAGrowingOneKeepsItsCutTail) {
  const Counts truth = inspect(day_file(0));
  const auto bytes = read_all(day_file(0));
  {
    pipeline::Ingest ingest(c_, &ctx_);
    store::Store db(c_.paths.database, store::Store::Mode::read_only);
    const fs::path whole = fs::path(c_.paths.spool) / "a_whole.bin";
    fs::copy_file(day_file(0), whole);
    fs::last_write_time(whole, fs::file_time_type::clock::now() - 10s);  // arrived ten seconds ago
    ingest.step(5ms);  // one round: every batch of the file, the last one with it
    EXPECT_EQ(db.cursor("ingest", "offset:a_whole.bin").value_or("0"), std::to_string(bytes.size()))
        << "a file that no longer changes is read to its end in the round that first sees it";
    EXPECT_EQ(inspect(archive("2023-11-20")).valid(telemetry::Apid::fgm), truth.valid(telemetry::Apid::fgm));
  }
  // Another pass, arriving in two writes: the first ends inside a packet (the sizes of the
  // packets differ, so an odd cut near the middle falls inside one), the second a moment later.
  fs::remove_all(work_);
  c_ = test::local_config(sim_, work_, test::Sockets::inproc);
  c_.ingest.idle_complete_s = 0.5;
  fs::create_directories(c_.paths.spool);
  pipeline::Ingest ingest(c_, &ctx_);
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  const fs::path growing = fs::path(c_.paths.spool) / "b_growing.bin";
  const std::size_t cut = bytes.size() / 2 + 37;
  write_all(growing, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut)));
  ingest.step(5ms);
  const auto held = std::stoull(db.cursor("ingest", "offset:b_growing.bin").value_or("0"));
  EXPECT_GT(held, cut / 2) << "what has arrived is read";
  EXPECT_LT(held, cut) << "the octets of the cut packet (and its look-ahead) wait for the rest";
  {
    std::ofstream out(growing, std::ios::binary | std::ios::app);
    out.write(reinterpret_cast<const char*>(bytes.data() + cut), static_cast<std::streamsize>(bytes.size() - cut));
  }
  ASSERT_TRUE(run_until({&ingest}, [&] {
    const auto d = db.ingest_days();
    return !d.empty() && d.front().complete &&
           db.cursor("ingest", "offset:b_growing.bin").value_or("0") == std::to_string(bytes.size());
  }));
  const Counts a = inspect(archive("2023-11-20"));
  for (telemetry::Apid id : telemetry::kAllApids) EXPECT_EQ(a.valid(id), truth.valid(id)) << telemetry::apid_name(id);
  const auto day = db.ingest_days().front();
  EXPECT_EQ(day.rejected.value("truncated", std::uint64_t{0}), 0u) << "no packet is cut in two";
}

// The attack flipped one octet of a day's archive: its index failed to load, stayed half-built,
// and the retry trusted it (6,618 packets archived a second time). Half the day is ingested; the
// service stops; one octet of the archive is damaged; a restarted ingest is given the whole day.
// While the archive is damaged nothing is appended to it (the load fails each time, naming the
// archive); once it is mended, the day is completed with every packet once.
TEST_F(IngestReliability, AnArchiveIndexThatFailsToLoadIsNeverUsedHalfBuilt) {
  const auto bytes = read_all(day_file(0));
  const fs::path spool = c_.paths.spool;
  write_all(spool / "a-half.bin", {bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(bytes.size() / 2)});
  {
    pipeline::Ingest ingest(c_, &ctx_);
    store::Store db(c_.paths.database, store::Store::Mode::read_only);
    ASSERT_TRUE(run_until({&ingest}, [&] { return db.cursor("ingest", "offset:a-half.bin").has_value(); }));
  }
  const auto archived = read_all(archive("2023-11-20"));
  auto damaged = archived;
  damaged[damaged.size() / 2] ^= 0x5a;  // inside a packet: its CRC fails
  write_all(archive("2023-11-20"), damaged);
  pipeline::Ingest ingest(c_, &ctx_);
  write_all(spool / "b-whole.bin", bytes);
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  const auto until = std::chrono::steady_clock::now() + 4s;
  run_until({&ingest}, [&] { return std::chrono::steady_clock::now() > until; });
  ASSERT_FALSE(db.failures().empty()) << "a damaged archive is a failing unit";
  EXPECT_NE(db.failures()[0].reason.find("MSS1A_2023-11-20.bin"), std::string::npos) << db.failures()[0].reason;
  EXPECT_EQ(fs::file_size(archive("2023-11-20")), archived.size()) << "nothing appended beside a damaged index";
  write_all(archive("2023-11-20"), archived);  // mended
  ASSERT_TRUE(run_until({&ingest}, [&] { return !db.ingest_days().empty() && db.ingest_days()[0].complete; }, 60s));
  const Counts a = inspect(archive("2023-11-20"));
  const Counts truth = inspect(day_file(0));
  for (telemetry::Apid id : telemetry::kAllApids) {
    EXPECT_EQ(a.valid(id), truth.valid(id)) << telemetry::apid_name(id);
    EXPECT_EQ(a.stats.of(id).duplicates, 0u) << telemetry::apid_name(id);
    EXPECT_EQ(db.ingest_days()[0].counts[std::string(telemetry::apid_name(id))]["valid"].get<std::uint64_t>(), truth.valid(id));
  }
}

// A kill between the archive append and the store commit of a new day's first batch left an
// archive with no committed size, which start-up took as it was (the history then said FGM
// 78,685 and 46,257 duplicates for 86,400 and 3). Day 1 is ingested; day 2's first octets are
// appended to its archive with no commit; the restarted ingest removes them, and day 2 delivered
// again is counted exactly as the file holds it.
TEST_F(IngestReliability, ANewDaysFirstAppendThatWasNeverCommittedIsRemovedAtStart) {
  {
    pipeline::Ingest ingest(c_, &ctx_);
    fs::copy_file(day_file(0), fs::path(c_.paths.spool) / "a.bin");
    store::Store db(c_.paths.database, store::Store::Mode::read_only);
    ASSERT_TRUE(run_until({&ingest}, [&] { return db.cursor("ingest", "offset:a.bin").value_or("0") == std::to_string(fs::file_size(day_file(0))); }));
  }
  const auto day2 = read_all(day_file(1));
  write_all(archive("2023-11-21"), {day2.begin(), day2.begin() + 100000});  // appended, never committed
  pipeline::Ingest restarted(c_, &ctx_);
  EXPECT_FALSE(fs::exists(archive("2023-11-21"))) << "an archive no commit ever covered is removed";
  fs::copy_file(day_file(1), fs::path(c_.paths.spool) / "b.bin");
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  ASSERT_TRUE(run_until({&restarted}, [&] { return db.ingest_days().size() == 2 && db.ingest_days()[1].complete; }));
  const Counts truth = inspect(day_file(1));
  const auto d = db.ingest_days()[1];
  for (telemetry::Apid id : telemetry::kAllApids) {
    const std::string n(telemetry::apid_name(id));
    EXPECT_EQ(d.counts[n]["valid"].get<std::uint64_t>(), truth.valid(id)) << n;
    EXPECT_EQ(d.counts[n]["duplicates"].get<std::uint64_t>(), 0u) << n;
    EXPECT_EQ(inspect(archive("2023-11-21")).valid(id), truth.valid(id)) << n;
  }
}

// A database lost while the archive survived made every packet a duplicate (valid 0), and a
// zero-length database silently became a new one. Now a service refuses to start beside a
// non-empty archive without its database, naming both and the rebuild; the rebuild gives the
// history's valid counts and completion back from the archive, and the restarted ingest adds
// nothing (the spool files are known to be archived).
TEST_F(IngestReliability, ADatabaseLostBesideItsArchiveIsRefusedThenRebuiltFromTheArchive) {
  fs::copy_file(day_file(0), fs::path(c_.paths.spool) / "a.bin");
  fs::copy_file(day_file(1), fs::path(c_.paths.spool) / "b.bin");
  std::vector<store::IngestDay> before;
  {
    pipeline::Ingest ingest(c_, &ctx_);
    store::Store db(c_.paths.database, store::Store::Mode::read_only);
    ASSERT_TRUE(run_until({&ingest}, [&] { return db.ingest_days().size() == 2 && db.ingest_days()[1].complete; }));
    before = db.ingest_days();
  }
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(c_.paths.database + suffix);
  for (bool zero_length : {false, true}) {
    if (zero_length) std::ofstream(c_.paths.database).flush();
    try {
      pipeline::Ingest refused(c_, &ctx_);
      ADD_FAILURE() << "a service started without its database beside a non-empty archive";
    } catch (const std::exception& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(c_.paths.database), std::string::npos) << m;
      EXPECT_NE(m.find(zero_length ? "is empty" : "is missing"), std::string::npos) << m;
      EXPECT_NE(m.find("fgmcal store rebuild"), std::string::npos) << m;
    }
  }
  const auto r = pipeline::rebuild_ingest_history(c_, false);
  EXPECT_EQ(r.days, 2u);
  EXPECT_EQ(r.spool_files_read, 2u);
  EXPECT_THROW(pipeline::rebuild_ingest_history(c_, false), std::runtime_error) << "a history is not replaced unasked";
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  auto rebuilt = db.ingest_days();
  ASSERT_EQ(rebuilt.size(), 2u);
  EXPECT_TRUE(rebuilt[0].complete) << "the archive holds data well into the next day";
  for (std::size_t k = 0; k < 2; ++k)
    for (telemetry::Apid id : telemetry::kAllApids) {
      const std::string n(telemetry::apid_name(id));
      EXPECT_EQ(rebuilt[k].counts[n]["valid"], before[k].counts[n]["valid"]) << rebuilt[k].date << " " << n;
    }
  const auto sizes = std::make_pair(fs::file_size(archive("2023-11-20")), fs::file_size(archive("2023-11-21")));
  pipeline::Ingest restarted(c_, &ctx_);
  ASSERT_TRUE(run_until({&restarted}, [&] { return db.ingest_days().size() == 2 && db.ingest_days()[1].complete; }));
  const auto until = std::chrono::steady_clock::now() + 2s;
  run_until({&restarted}, [&] { return std::chrono::steady_clock::now() > until; });
  EXPECT_EQ(std::make_pair(fs::file_size(archive("2023-11-20")), fs::file_size(archive("2023-11-21"))), sizes);
  for (const auto& d : db.ingest_days())
    for (telemetry::Apid id : telemetry::kAllApids)
      EXPECT_EQ(d.counts[std::string(telemetry::apid_name(id))]["duplicates"].get<std::uint64_t>(), 0u)
          << d.date << ": the spool files are not read again as duplicates";
  EXPECT_TRUE(db.failures().empty());
}

namespace {
int free_tcp_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t n = sizeof a;
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(fd);
  return ntohs(a.sin_port);
}

std::uint64_t live_segments_on_disk(const fs::path& spool) {
  std::uint64_t n = 0;
  for (const auto& e : fs::directory_iterator(spool))
    if (e.path().filename().string().rfind("live-", 0) == 0) n += e.file_size();
  return n;
}
}  // namespace

// The attack put 300 MiB of junk into spool/live_input.bin in 4 s from one local peer (never
// rotated, never removed), real data waited 55 s behind it, and its rejects appeared nowhere.
// Here a flooder (source address 127.0.0.2) sends 64 MiB of junk as fast as it can while the
// ground station (127.0.0.1) sends a real day cut into 7,777-octet messages (packets split
// across messages). Every packet of the day is archived once; the flood is refused beyond its
// rate (counted per day in the history and in total for /metrics); the live segments on disk
// never exceed ingest.live_max_octets, and once archived they are removed.
TEST_F(IngestReliability, LiveInputIsBoundedRotatedRemovedAndFairPerPeer) {
  const int port = free_tcp_port();
  c_.endpoints.input = "tcp://127.0.0.1:" + std::to_string(port);
  c_.ingest.live_rotate_s = 0.5;
  c_.ingest.live_rotate_octets = 1 << 20;
  c_.ingest.live_max_octets = 4 << 20;
  c_.ingest.live_peer_junk_octets_per_s = 1 << 20;
  c_.ingest.idle_complete_s = 2.0;
  pipeline::Ingest ingest(c_, &ctx_);
  zmq::context_t peers;
  auto pusher = [&](const std::string& endpoint) {
    zmq::socket_t s(peers, zmq::socket_type::push);
    s.set(zmq::sockopt::sndhwm, 0);
    s.connect(endpoint);
    return s;
  };
  auto message = [](std::span<const std::uint8_t> octets, std::uint64_t seq) {
    bus::Message m;
    m.topic = bus::topic::raw;
    m.header = {"test", seq, 0.0, time::now_utc()};
    m.payload.assign(octets.begin(), octets.end());
    return bus::encode(m);
  };
  zmq::socket_t flood = pusher("tcp://127.0.0.2:0;127.0.0.1:" + std::to_string(port));
  zmq::socket_t station = pusher("tcp://127.0.0.1:" + std::to_string(port));
  std::atomic<bool> flooding{true};
  const auto flood_start = std::chrono::steady_clock::now();
  std::thread flooder([&] {
    std::vector<std::uint8_t> junk(1 << 16);
    std::mt19937 rng(5);
    for (std::uint64_t k = 0; k < 1024 && flooding; ++k) {
      for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
      auto f = message(junk, k);
      zmq::send_multipart(flood, f);
    }
  });
  const auto day = read_all(day_file(0));
  for (std::size_t at = 0, k = 0; at < day.size(); at += 7777, ++k) {
    auto f = message(std::span(day.data() + at, std::min<std::size_t>(7777, day.size() - at)), k);
    zmq::send_multipart(station, f);
  }
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  const std::uint64_t fgm = inspect(day_file(0)).valid(telemetry::Apid::fgm);
  std::uint64_t peak = 0;
  auto valid = [&] {
    const auto d = db.ingest_days();
    return d.empty() ? std::uint64_t{0} : d[0].counts["FGM"]["valid"].get<std::uint64_t>();
  };
  const bool all = run_until({&ingest}, [&] {
    peak = std::max(peak, live_segments_on_disk(c_.paths.spool));
    return valid() == fgm;
  }, 90s);
  flooding = false;
  flooder.join();
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - flood_start).count();
  if (!all) {
    for (const auto& e : fs::directory_iterator(c_.paths.spool))
      std::printf("%s %ju offset %s\n", e.path().filename().c_str(), static_cast<std::uintmax_t>(e.file_size()),
                  db.cursor("ingest", "offset:" + e.path().filename().string()).value_or("-").c_str());
    std::printf("refused %s\n", db.cursor("ingest", "live_rejected").value_or("-").c_str());
    for (const auto& d : db.ingest_days()) std::printf("%s %s %s\n", d.date.c_str(), d.counts.dump().c_str(), d.rejected.dump().c_str());
  }
  ASSERT_TRUE(all) << valid() << " of " << fgm << " FGM packets archived from the live input";
  EXPECT_LE(peak, c_.ingest.live_max_octets + (1u << 20)) << "live segments on disk (the bound, and one message of at most 1 MiB)";
  const Counts a = inspect(archive("2023-11-20"));
  EXPECT_EQ(a.valid(telemetry::Apid::fgm), fgm);
  EXPECT_EQ(a.stats.of(telemetry::Apid::fgm).duplicates, 0u);
  // The flood's refusals: in total (for /metrics) and on the day in the history.
  const auto total = nlohmann::json::parse(db.cursor("ingest", "live_rejected").value_or("{}"));
  // At most two seconds' burst plus the rate over the time the flood lasted get through: of
  // 64 KiB messages at 1 MiB/s, 16 a second.
  const double admitted_at_most = (2.0 + elapsed) * 16.0 + 1.0;
  EXPECT_GE(total.value("live_rate", 0.0), 1024.0 - admitted_at_most) << total << " after " << elapsed << " s";
  ASSERT_TRUE(run_until({&ingest}, [&] { return live_segments_on_disk(c_.paths.spool) == 0; }, 30s))
      << "closed segments are removed once archived";
  const auto d = db.ingest_days();
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rejected.value("live_rate", 0), total.value("live_rate", 0)) << d[0].rejected;
}

// Plausible time across batches and restarts: a small file (6 packets, consistent among
// themselves) dated five months before the stream, delivered after a restart, was judged against
// its own packets and made a day of its own. Now each batch starts from the stream's persisted
// recent time: the six are rejected as `time`, no day is made and no cursor moves; a whole day
// from the past (a legitimate backfill) is still taken, the reader's window moving within it.
TEST_F(IngestReliability, ASmallFileFarFromTheStreamsPersistedTimeIsRejectedAcrossARestart) {
  {
    pipeline::Ingest ingest(c_, &ctx_);
    fs::copy_file(day_file(1), fs::path(c_.paths.spool) / "b-day2.bin");
    store::Store db(c_.paths.database, store::Store::Mode::read_only);
    ASSERT_TRUE(run_until({&ingest}, [&] {
      return db.cursor("ingest", "offset:b-day2.bin") == std::to_string(fs::file_size(day_file(1)));
    }));
  }
  const auto bytes = read_all(day_file(0));
  std::vector<std::uint8_t> stray;
  std::size_t pos = 0;
  for (int k = 0; k < 6; ++k) {
    telemetry::Packet p;
    const auto r = telemetry::decode(std::span(bytes.data() + pos, bytes.size() - pos), p);
    ASSERT_EQ(r.status, telemetry::DecodeStatus::ok);
    pos += r.octets;
    p.time.coarse -= 150u * 86400u;  // 2023-06-23: inside the mission window, before the wall clock
    telemetry::encode(p, stray);
  }
  pipeline::Ingest restarted(c_, &ctx_);
  store::Store db(c_.paths.database, store::Store::Mode::read_only);
  const std::string max_time = db.cursor("ingest", "max_time").value_or("");
  write_all(fs::path(c_.paths.spool) / "c-stray.bin", stray);
  ASSERT_TRUE(run_until({&restarted}, [&] { return db.cursor("ingest", "offset:c-stray.bin") == std::to_string(stray.size()); }));
  for (const auto& d : db.ingest_days()) EXPECT_NE(d.date.substr(0, 7), "2023-06") << "a day made of six stray packets";
  EXPECT_EQ(db.cursor("ingest", "max_time").value_or(""), max_time);
  // Rejects of a batch without a day wait for the next batch's day.
  EXPECT_EQ(nlohmann::json::parse(db.cursor("ingest", "pending_rejected").value_or("{}")).value("time", 0), 6)
      << db.cursor("ingest", "pending_rejected").value_or("-") << " " << db.ingest_days()[0].rejected << " " << db.ingest_days().size();
  // The day before, delivered late and whole: taken.
  fs::copy_file(day_file(0), fs::path(c_.paths.spool) / "d-day1.bin");
  ASSERT_TRUE(run_until({&restarted}, [&] { return db.ingest_days().size() == 2; }));
  ASSERT_TRUE(run_until({&restarted}, [&] {
    return db.ingest_days()[0].counts["FGM"]["valid"].get<std::uint64_t>() == inspect(day_file(0)).valid(telemetry::Apid::fgm);
  }, 60s));
}
