#include "libmesh/atomic_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <stdexcept>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ReadTextFile;
using testing::ScratchDir;

size_t CountEntries(const fs::path& folder) {
  size_t n = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(folder)) ++n;
  return n;
}

TEST(AtomicOutputFile, NothingAtDestinationUntilCommit) {
  ScratchDir dir;
  const std::string dest = dir.File("out.txt");
  AtomicOutputFile out(dest);
  out.stream() << "hello";
  out.stream().flush();
  EXPECT_FALSE(fs::exists(dest));
  EXPECT_TRUE(fs::exists(out.temp_path()));
  // The temporary keeps the extension (format-by-extension writers) and is hidden.
  EXPECT_EQ(out.temp_path().extension(), ".txt");
  EXPECT_EQ(out.temp_path().filename().string().front(), '.');
  EXPECT_EQ(out.temp_path().parent_path(), fs::path(dest).parent_path());
  out.Commit();
  EXPECT_TRUE(fs::exists(dest));
  EXPECT_FALSE(fs::exists(out.temp_path()));
  EXPECT_EQ(ReadTextFile(dest), "hello");
}

TEST(AtomicOutputFile, AbandonedWriteLeavesNothing) {
  ScratchDir dir;
  const std::string dest = dir.File("out.bin");
  try {
    AtomicOutputFile out(dest);
    out.stream() << "partial";
    throw std::runtime_error("stage failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_FALSE(fs::exists(dest));
  EXPECT_EQ(CountEntries(dir.path()), 0u);
}

TEST(AtomicOutputFile, FailedRewriteKeepsPreviousFile) {
  ScratchDir dir;
  const std::string dest = dir.File("result.txt");
  WriteFileAtomic(dest, "complete v1");
  EXPECT_THROW(WriteFileAtomicWith(dest, [](const fs::path&) { throw Error({"x"}, "interrupted"); }), Error);
  EXPECT_EQ(ReadTextFile(dest), "complete v1");
  EXPECT_EQ(CountEntries(dir.path()), 1u);
}

TEST(AtomicOutputFile, ReplacesExistingFile) {
  ScratchDir dir;
  const std::string dest = dir.File("a.json");
  WriteFileAtomic(dest, "one");
  WriteFileAtomic(dest, "two");
  EXPECT_EQ(ReadTextFile(dest), "two");
}

TEST(AtomicOutputFile, WriterByNameGetsTempPath) {
  ScratchDir dir;
  const std::string dest = dir.File("image.png");
  WriteFileAtomicWith(dest, [&](const fs::path& temp) {
    EXPECT_NE(temp, fs::path(dest));
    EXPECT_EQ(temp.extension(), ".png");
    testing::WriteTextFile(temp.string(), "png bytes");
  });
  EXPECT_EQ(ReadTextFile(dest), "png bytes");
}

TEST(AtomicOutputFile, MissingFolderIsAnErrorNamingThePath) {
  ScratchDir dir;
  const std::string dest = dir.File("no/such/folder/out.txt");
  try {
    WriteFileAtomic(dest, "x");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(dest));
    EXPECT_THAT(e.what(), HasSubstr("folder does not exist"));
  }
}

TEST(AtomicOutputFile, WriterThatWritesNothingIsAnError) {
  ScratchDir dir;
  const std::string dest = dir.File("empty.exr");
  EXPECT_THROW(WriteFileAtomicWith(dest, [](const fs::path&) {}), Error);
  EXPECT_FALSE(fs::exists(dest));
}

TEST(AtomicOutputFile, DoubleCommitIsAnError) {
  ScratchDir dir;
  AtomicOutputFile out(dir.File("x.txt"));
  out.stream() << "x";
  out.Commit();
  EXPECT_THROW(out.Commit(), Error);
}

}  // namespace
}  // namespace meshloc
