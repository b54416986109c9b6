pub mod row_blocks;
