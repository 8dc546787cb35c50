// Atomic writes: temporary names unique per writer, and a file written by many writers at once is
// always one writer's whole contents.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <set>
#include <thread>

#include "canomap/core/files.hpp"
#include "test_meshes.hpp"

using namespace canomap;
namespace fs = std::filesystem;

TEST(Files, TemporaryNamesAreUniqueAndNameTheHost) {
  char host[256] = {0};
  ::gethostname(host, sizeof host - 1);
  std::set<std::string> names;
  for (int i = 0; i < 1000; ++i) names.insert(temporaryPathFor("/data/scene/frame.json").filename().string());
  EXPECT_EQ(names.size(), 1000u);
  const std::string one = *names.begin();
  EXPECT_NE(one.find(std::string(host).substr(0, 64)), std::string::npos) << one;
  EXPECT_NE(one.find(std::to_string(::getpid())), std::string::npos) << one;
  EXPECT_EQ(temporaryPathFor("/data/scene/frame.json").parent_path(), fs::path("/data/scene"));
}

TEST(Files, ConcurrentWritersOfOneFileNeverMixTheirContents) {
  // Two writers in one process share a PID: with PID-only temporary names they wrote the same
  // temporary file (mixed contents, failed renames).
  const fs::path dir = test::scratchDir("atomic_writes");
  const fs::path target = dir / "marker.json";
  const std::string a(100000, 'a'), b(50000, 'b');
  std::atomic<int> failures{0};
  auto writer = [&](const std::string& text) {
    for (int i = 0; i < 200; ++i) try {
        writeFileAtomic(target, text, i % 50 == 0);
      } catch (const std::exception&) {
        ++failures;
      }
  };
  std::thread t1(writer, a), t2(writer, b);
  t1.join(), t2.join();
  EXPECT_EQ(failures.load(), 0);
  const std::string now = readFile(target);
  EXPECT_TRUE(now == a || now == b) << now.size();
  int leftovers = 0;
  for (const auto& e : fs::directory_iterator(dir)) leftovers += e.path().filename().string().rfind(".tmp-", 0) == 0;
  EXPECT_EQ(leftovers, 0);
}

TEST(Files, AProcessTagIsDeadOnlyWhenItsProcessOnThisHostHasExited) {
  const std::string& mine = processTag();
  EXPECT_FALSE(isDeadProcessTag(mine));  // this process runs
  const std::string host = mine.substr(0, mine.rfind('-'));
  // A child that has exited and been reaped: its PID names no process.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(isDeadProcessTag(host + "-" + std::to_string(child)));
  EXPECT_FALSE(isDeadProcessTag(host + "-" + std::to_string(::getppid())));  // the parent runs
  // Another host's processes cannot be checked from here; names that are not tags are not dead.
  EXPECT_FALSE(isDeadProcessTag("another-host-" + std::to_string(child)));
  EXPECT_FALSE(isDeadProcessTag(host + "-"));
  EXPECT_FALSE(isDeadProcessTag(host + "-12ab"));
  EXPECT_FALSE(isDeadProcessTag("frame.json"));
}
